"""Per-run bus credentials and the router's access control: who may join a run's Zenoh bus, and say what.

:func:`create_credentials` gives every process of one run a fresh random password: the world, each robot id (the station
is robot 0), one telemetry reader (the *monitor*) and one *relay*, the login of a second machine's router
(:mod:`deploy.processes.router`). It writes them into ``<run dir>/bus-auth/``, a directory of mode 0700, every file
created with mode 0600 (never widened and then narrowed). There is the router's Zenoh user-password dictionary
(``router.usrpwd``, ``user:password`` per line), and one small JSON credentials file per process
(``robot-7.credentials.json``: run id, user, password), handed to it with ``--credentials FILE``.
:func:`read_credentials` refuses a file that others may read. This module imports no Zenoh, so the launcher can create
the files without loading it (tests/test_import_claims.py).

The router (the world's session) gets :func:`router_security`. Its dictionary keeps a client with no or a wrong password
from opening a session at all. Its ``access_control`` section (:func:`access_control`) is generated from
:data:`protocol.keys.ROBOT_KEYS` and :data:`protocol.keys.WORLD_KEYS`, so no key is forgotten. It denies by default and
matches clients by user name:

- robot K may put only on its own outgoing keys (actuator, radio tx) and declare only its own liveliness token. It may
  subscribe only to its own incoming keys (sensor, radio rx) and to the world's announcements (control, and the world's
  liveliness token). It hears the router's subscriptions to the robots' outgoing keys: without them, Zenoh's write-side
  filtering would never send a declared publisher's samples;
- the monitor may only subscribe to telemetry and the world's liveliness token;
- the relay may speak for any robot; the relay router's own access control holds each of its agents to its keys;
- the world may write every key the robots read (sensor, radio rx, control, telemetry, its token) and read every key the
  robots write.

The ACL filters traffic between the router and its *clients*. The world's own session is the router, whose puts and
subscriptions are local and never filtered; the world's credentials serve when it runs as a client of a separate router.
Every client gets :func:`client_security` (its user and password), and :func:`tls_security` adds TLS (server
authentication, optionally mutual) from certificate files the user supplies. Every function returns the settings as
``{json5 key: JSON value}`` for ``zenoh.Config.insert_json5``; :func:`apply` inserts them.
"""

from __future__ import annotations

import json
import os
import stat
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, Protocol

from base.errors import SwarmfwError
from deploy.experiment import run_files
from protocol import keys
from protocol.radio import ROBOT_ID_MAX

DICTIONARY_FILE = "router.usrpwd"
CREDENTIALS_SUFFIX = ".credentials.json"
WORLD_USER = "world"
MONITOR_USER = "monitor"
RELAY_USER = "relay"
UPSTREAM_SUBJECT = "upstream"
"""A ``swarmfw router`` on another machine: it speaks for the robots behind it, whose own router checks them."""
PASSWORD_BYTES = 32
"""Random bytes in each password (sent as 43 URL-safe base64 characters)."""

_USRPWD = "transport/auth/usrpwd"
_TLS = "transport/link/tls"

Flow = Literal["ingress", "egress"]
"""Seen from the router: ``ingress`` is what a client sends it, ``egress`` what it sends the client."""


class ConfigLike(Protocol):
    """What :func:`apply` needs of a ``zenoh.Config``."""

    def insert_json5(self, key: str, value: str, /) -> None: ...


@dataclass(frozen=True)
class Credentials:
    """One process's login on one run's bus."""

    run: str
    user: str
    password: str


@dataclass(frozen=True)
class RunCredentials:
    """The files :func:`create_credentials` wrote for one run."""

    directory: Path
    dictionary_file: Path
    world: Path
    monitor: Path
    robots: Mapping[int, Path]
    relay: Path | None = None

    def robot(self, robot_id: int) -> Path:
        """The credentials file of robot ``robot_id`` (0: the station)."""
        return self.robots[robot_id]


def robot_user(robot_id: int) -> str:
    """The user name of robot ``robot_id`` on the bus (``robot-0`` is the station)."""
    if not 0 <= robot_id <= ROBOT_ID_MAX:
        raise ValueError(f"robot id {robot_id!r} is outside 0..{ROBOT_ID_MAX}")
    return f"robot-{robot_id:d}"


# --- the files --------------------------------------------------------------------------------------------------


def create_credentials(run: str, robot_ids: Iterable[int], run_dir: Path) -> RunCredentials:
    """Fresh random credentials for the world, every robot in ``robot_ids`` and the monitor, written (0600) into
    ``run_dir/bus-auth/``; the credentials of an earlier run there are removed first."""
    run = keys.validate_run_id(run)
    ids = sorted(set(robot_ids))
    users = [WORLD_USER, MONITOR_USER, RELAY_USER, *(robot_user(rid) for rid in ids)]
    directory = Path(run_dir) / run_files.AUTH_DIR
    _fresh_directory(directory)
    import secrets  # here, not at the top: it loads OpenSSL (about 4 MiB), which an agent reading its file never needs

    logins = [Credentials(run, user, secrets.token_urlsafe(PASSWORD_BYTES)) for user in users]
    dictionary = directory / DICTIONARY_FILE
    _write_secret(dictionary, "".join(f"{login.user}:{login.password}\n" for login in logins))
    paths: dict[str, Path] = {}
    for login in logins:
        paths[login.user] = path = directory / f"{login.user}{CREDENTIALS_SUFFIX}"
        _write_secret(path, json.dumps({"run": login.run, "user": login.user, "password": login.password}) + "\n")
    robots = {rid: paths[robot_user(rid)] for rid in ids}
    return RunCredentials(directory, dictionary, paths[WORLD_USER], paths[MONITOR_USER], robots, paths[RELAY_USER])


def read_credentials(path: Path, run: str | None = None) -> Credentials:
    """The credentials in ``path``; a :class:`SwarmfwError` if the file is missing, malformed, readable by group
    or others, or (with ``run``) made for another run."""
    text = _read_secret(Path(path))
    try:
        fields = json.loads(text)
        login = Credentials(str(fields["run"]), str(fields["user"]), str(fields["password"]))
    except (ValueError, KeyError, TypeError):
        raise SwarmfwError(f"credentials file {path} is not a swarmfw credentials file") from None
    if not login.user or not login.password or ":" in login.user:
        raise SwarmfwError(f"credentials file {path} holds no valid user and password")
    if run is not None and login.run != run:
        raise SwarmfwError(f"credentials file {path} is for run {login.run!r}, not {run!r}")
    return login


def client_credentials(path: Path) -> tuple[str, str]:
    """``(user, password)`` from a credentials file (see :func:`read_credentials`)."""
    login = read_credentials(path)
    return login.user, login.password


def _fresh_directory(directory: Path) -> None:
    """An empty directory of mode 0700 at ``directory``: an earlier run's credential files there are removed,
    anything else there is an error (never deleted)."""
    if directory.is_symlink() or (directory.exists() and not directory.is_dir()):
        raise SwarmfwError(f"{directory} exists and is not a directory")
    if directory.exists():
        for entry in directory.iterdir():
            if entry.is_file() and (entry.name == DICTIONARY_FILE or entry.name.endswith(CREDENTIALS_SUFFIX)):
                entry.unlink()
        try:
            directory.rmdir()
        except OSError:
            raise SwarmfwError(f"{directory} holds files that are not swarmfw credentials; remove them") from None
    directory.parent.mkdir(parents=True, exist_ok=True)
    os.mkdir(directory, 0o700)


def _write_secret(path: Path, text: str) -> None:
    """Write ``text`` to a new file created with mode 0600 (never an existing file, never through a symlink)."""
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | os.O_CLOEXEC
    fd = os.open(path, flags, 0o600)
    with os.fdopen(fd, "w", encoding="utf-8") as out:
        out.write(text)


def _read_secret(path: Path) -> str:
    try:
        fd = os.open(path, os.O_RDONLY | os.O_CLOEXEC)
    except OSError as err:
        raise SwarmfwError(f"cannot read credentials file {path}: {err.strerror}") from None
    with os.fdopen(fd, encoding="utf-8") as source:
        mode = os.fstat(source.fileno()).st_mode
        if mode & (stat.S_IRWXG | stat.S_IRWXO):
            raise SwarmfwError(f"credentials file {path} is open to others (mode {mode & 0o777:04o}); chmod 600 it")
        return source.read()


# --- access control ---------------------------------------------------------------------------------------------

_Grant = tuple[Flow, tuple[str, ...], tuple[str, ...]]  # flow, messages, key expressions


def _writes(key_exprs: Iterable[str], token: bool, subscribed_as: Iterable[str]) -> list[_Grant]:
    """A writer's grants: put (or declare a token) on ``key_exprs``; hear the subscriptions ``subscribed_as``."""
    key_exprs = tuple(key_exprs)
    if token:
        return [("ingress", ("liveliness_token",), key_exprs)]
    return [("ingress", ("put",), key_exprs), ("egress", ("declare_subscriber",), tuple(subscribed_as))]


def _reads(key_exprs: Iterable[str], token: bool) -> list[_Grant]:
    """A reader's grants: subscribe to ``key_exprs`` (or watch their tokens) and receive what is sent there."""
    key_exprs = tuple(key_exprs)
    if token:
        watch = ("declare_liveliness_subscriber", "liveliness_query")
        return [("ingress", watch, key_exprs), ("egress", ("liveliness_token",), key_exprs)]
    return [("ingress", ("declare_subscriber",), key_exprs), ("egress", ("put",), key_exprs)]


def _robot_grants(run: str, robot_id: int) -> list[_Grant]:
    grants: list[_Grant] = []
    for kind in keys.ROBOT_KEYS:
        own = [kind.key(run, robot_id)]
        grants += _writes(own, kind.token, [kind.every(run)]) if kind.from_robot else _reads(own, kind.token)
    for world_key in keys.WORLD_KEYS:
        if world_key.robots_read:
            grants += _reads([world_key.build(run)], world_key.token)
    return grants


def _monitor_grants(run: str) -> list[_Grant]:
    grants: list[_Grant] = []
    for world_key in keys.WORLD_KEYS:
        if world_key.monitors_read:
            grants += _reads([world_key.build(run)], world_key.token)
    return grants


def _relay_grants(run: str) -> list[_Grant]:
    """A relay router speaks for any robot (its own access control checks each of its robots): every robot's
    outgoing keys, every robot's incoming keys and the world's announcements."""
    grants: list[_Grant] = []
    for kind in keys.ROBOT_KEYS:
        every = [kind.every(run)]
        grants += _writes(every, kind.token, every) if kind.from_robot else _reads(every, kind.token)
    for world_key in keys.WORLD_KEYS:
        if world_key.robots_read:
            grants += _reads([world_key.build(run)], world_key.token)
    return grants


def _world_grants(run: str) -> list[_Grant]:
    grants: list[_Grant] = []
    for kind in keys.ROBOT_KEYS:
        every = [kind.every(run)]
        grants += _reads(every, kind.token) if kind.from_robot else _writes(every, kind.token, every)
    for world_key in keys.WORLD_KEYS:
        key = [world_key.build(run)]
        grants += _writes(key, world_key.token, key)
    return grants


def access_control(run: str, robot_ids: Iterable[int], upstream_interfaces: Sequence[str] = ()) -> dict[str, Any]:
    """The router's ``access_control`` section for one run: default deny, one subject per user (module docstring).

    Grants the same for several users (the world's keys every robot reads) become one rule shared by their
    policies. Robots not in ``robot_ids`` match no subject, so everything they send is dropped.
    ``upstream_interfaces`` (a relay router's): the link to the world's router leaves on these network interfaces
    and carries the world's rights (the router it connects to does not log in back, so it has no user name; the
    relay listens for its agents on another interface, loopback, so nothing else arrives there).
    """
    run = keys.validate_run_id(run)
    grants_of: dict[str, list[_Grant]] = {
        WORLD_USER: _world_grants(run),
        MONITOR_USER: _monitor_grants(run),
        RELAY_USER: _relay_grants(run),
    }
    for rid in sorted(set(robot_ids)):
        grants_of[robot_user(rid)] = _robot_grants(run, rid)
    rule_ids: dict[_Grant, str] = {}
    rules: list[dict[str, Any]] = []
    policies: list[dict[str, Any]] = []
    for user, grants in grants_of.items():
        ids: list[str] = []
        for grant in grants:
            if grant not in rule_ids:
                flow, messages, key_exprs = grant
                rule_ids[grant] = rule_id = f"r{len(rules)}"
                rules.append(
                    {
                        "id": rule_id,
                        "permission": "allow",
                        "flows": [flow],
                        "messages": list(messages),
                        "key_exprs": list(key_exprs),
                    }
                )
            ids.append(rule_ids[grant])
        policies.append({"id": user, "subjects": [user], "rules": ids})
    subjects: list[dict[str, Any]] = [{"id": user, "usernames": [user]} for user in grants_of]
    if upstream_interfaces:
        subjects.append({"id": UPSTREAM_SUBJECT, "interfaces": list(upstream_interfaces)})
        policies.append({"id": UPSTREAM_SUBJECT, "subjects": [UPSTREAM_SUBJECT], "rules": policies[0]["rules"]})
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    }


# --- session settings -------------------------------------------------------------------------------------------


def router_security(
    credentials_file: Path, run: str, robot_ids: Iterable[int], upstream_interfaces: Sequence[str] = ()
) -> dict[str, str]:
    """The router's settings: its own login (the world's, or a relay's), the dictionary next to
    ``credentials_file``, and :func:`access_control` for ``run`` and ``robot_ids`` (``upstream_interfaces``: a
    relay's link to the world)."""
    login = read_credentials(credentials_file, run)
    dictionary = Path(credentials_file).resolve().parent / DICTIONARY_FILE
    _read_secret(dictionary)  # present, readable and private, or a SwarmfwError now rather than Zenoh's later
    return {
        f"{_USRPWD}/user": json.dumps(login.user),
        f"{_USRPWD}/password": json.dumps(login.password),
        f"{_USRPWD}/dictionary_file": json.dumps(str(dictionary)),
        "access_control": json.dumps(access_control(run, robot_ids, upstream_interfaces)),
    }


def client_security(credentials_file: Path, run: str | None = None) -> dict[str, str]:
    """A client's settings: the user and password in ``credentials_file`` (made for ``run``, if given)."""
    login = read_credentials(credentials_file, run)
    return {f"{_USRPWD}/user": json.dumps(login.user), f"{_USRPWD}/password": json.dumps(login.password)}


def tls_security(
    role: Literal["router", "client"],
    *,
    ca_file: Path,
    cert_file: Path | None = None,
    key_file: Path | None = None,
    mutual: bool = False,
) -> dict[str, str]:
    """TLS settings (``transport/link/tls/*``) from PEM files; endpoints must then be ``tls/HOST:PORT``.

    - router: ``listen_certificate`` and ``listen_private_key`` (``cert_file``, ``key_file``: required), and
      ``root_ca_certificate`` (``ca_file``) with ``enable_mtls`` when ``mutual`` (clients must show a certificate
      signed by that CA);
    - client: ``root_ca_certificate`` (``ca_file``, the CA that signed the router's certificate; the router's
      certificate must name the endpoint's host, ``verify_name_on_connect`` is left on), and with ``mutual``
      ``connect_certificate`` and ``connect_private_key`` (``cert_file``, ``key_file``: required) and
      ``enable_mtls`` (a client without it sends no certificate, and a mutual-TLS router refuses it).
    """
    settings = {f"{_TLS}/root_ca_certificate": _pem(ca_file)}
    if role == "router":
        if cert_file is None or key_file is None:
            raise SwarmfwError("a TLS router needs a certificate and its private key")
        settings[f"{_TLS}/listen_certificate"] = _pem(cert_file)
        settings[f"{_TLS}/listen_private_key"] = _pem(key_file)
        settings[f"{_TLS}/enable_mtls"] = json.dumps(mutual)
    elif mutual:
        if cert_file is None or key_file is None:
            raise SwarmfwError("a mutual-TLS client needs a certificate and its private key")
        settings[f"{_TLS}/connect_certificate"] = _pem(cert_file)
        settings[f"{_TLS}/connect_private_key"] = _pem(key_file)
        settings[f"{_TLS}/enable_mtls"] = json.dumps(True)  # without it the client sends no certificate
    return settings


def _pem(path: Path) -> str:
    resolved = Path(path).resolve()
    if not resolved.is_file() or not os.access(resolved, os.R_OK):
        raise SwarmfwError(f"cannot read TLS file {path}")
    return json.dumps(str(resolved))


def apply(config: ConfigLike, settings: Mapping[str, str]) -> None:
    """Insert every ``{json5 key: JSON value}`` of ``settings`` into ``config`` (a ``zenoh.Config``)."""
    for key, value in settings.items():
        config.insert_json5(key, value)


def add_tls_arguments(parser: Any) -> None:
    """``--tls-ca``, ``--tls-cert``, ``--tls-key``, ``--tls-mutual``: TLS with certificates the user supplies."""
    parser.add_argument("--tls-ca", type=Path, help="TLS: the CA certificate (PEM); endpoints become tls/HOST:PORT")
    parser.add_argument("--tls-cert", type=Path, help="TLS: this process's certificate (PEM)")
    parser.add_argument("--tls-key", type=Path, help="TLS: this process's private key (PEM)")
    parser.add_argument("--tls-mutual", action="store_true", help="TLS: clients show certificates too (mTLS)")


def tls_from_arguments(role: Literal["router", "client"], args: Any) -> dict[str, str]:
    """The TLS settings the ``--tls-*`` arguments ask for (none without ``--tls-ca``)."""
    if args.tls_ca is None:
        if args.tls_cert is not None or args.tls_key is not None or args.tls_mutual:
            raise SwarmfwError("--tls-cert, --tls-key and --tls-mutual need --tls-ca")
        return {}
    return tls_security(
        role, ca_file=args.tls_ca, cert_file=args.tls_cert, key_file=args.tls_key, mutual=args.tls_mutual
    )
