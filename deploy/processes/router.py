"""``swarmfw router``: a plain Zenoh router, to carry a run's traffic between machines.

A run's world is itself a router (``swarmfw world``), and agents on the world's machine connect to it directly. On a
second machine a ``swarmfw router`` listens for that machine's agents and connects to the world's router, so the agents
there reach the world through one link, whatever their number::

    machine A:  swarmfw world --listen tcp/0.0.0.0:7447 ...
                swarmfw agent --id 1 --connect tcp/127.0.0.1:7447 ...
    machine B:  swarmfw router --listen tcp/127.0.0.1:7448 --connect tcp/<A>:7447
                swarmfw agent --id 5 --connect tcp/127.0.0.1:7448 ...

With ``--credentials`` (the run's ``relay`` login, beside the run's ``router.usrpwd``) the router logs in to a secured
world as the relay, which may speak for any robot. It applies the run's own access control to the agents that connect to
it, so each of them is held to its own keys as on the world's machine. Its link to the world (``--upstream-interface``,
the network interface it leaves on) carries the world's rights. The router stores nothing, and multicast scouting and
gossip stay off (``deploy/bus/zenoh/router.json5``). It runs until SIGTERM or SIGINT (or ``--seconds``), and always
closes its session.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from base.errors import SwarmfwError
from deploy.bus import bus_auth
from deploy.bus.zenoh_config import StopFlag, close_session, open_session, session_config
from deploy.config.scenario import agent_ids, load_scenario
from protocol import keys


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="swarmfw router", description="A Zenoh router between machines of a run.")
    parser.add_argument("--listen", action="append", metavar="ENDPOINT", required=True, help="endpoint to listen on")
    parser.add_argument("--connect", action="append", metavar="ENDPOINT", help="a router to connect to (the world)")
    bus_auth.add_tls_arguments(parser)
    parser.add_argument(
        "--zenoh-config", type=Path, help="router session JSON5 (default: deploy/bus/zenoh/router.json5)"
    )
    parser.add_argument("--seconds", type=float, help="stop after this long (default: run until stopped)")
    parser.add_argument(
        "--credentials",
        type=Path,
        help="the run's relay credentials (OUT/bus-auth/relay.credentials.json, beside router.usrpwd): log in to "
        "the world and check this machine's agents with the run's access control (needs --run and --scenario)",
    )
    parser.add_argument(
        "--upstream-interface",
        action="append",
        metavar="IFACE",
        help="with --credentials: the network interface the link to the world leaves on (it gets the world's "
        "rights; listen for agents on loopback only)",
    )
    parser.add_argument("--run", help="with --credentials: the run id")
    parser.add_argument("--scenario", type=Path, help="with --credentials: the run's scenario (its robots)")
    return parser


def main(argv: list[str]) -> int:
    args = _parser().parse_args(argv)
    if args.seconds is not None and not args.seconds > 0:
        raise SwarmfwError(f"--seconds {args.seconds:g}: must be positive")
    config = session_config("router", config_file=args.zenoh_config, listen=args.listen, connect=args.connect or [])
    if args.credentials is not None:
        if args.run is None or args.scenario is None or not args.upstream_interface:
            raise SwarmfwError(
                "--credentials needs --run, --scenario (the robots the access control admits) and "
                "--upstream-interface (where the link to the world leaves)"
            )
        run = keys.validate_run_id(args.run)
        agents = agent_ids(load_scenario(args.scenario))
        security = bus_auth.router_security(args.credentials, run, agents, args.upstream_interface)
        bus_auth.apply(config, security)
    bus_auth.apply(config, bus_auth.tls_from_arguments("router", args))
    stop = StopFlag()
    stop.install_signal_handlers()
    session = open_session(config, "router")
    try:
        print(f"swarmfw router: listening on {', '.join(args.listen)}", file=sys.stderr, flush=True)
        waited = 0.0
        while not stop.wait(0.25):
            waited += 0.25
            if args.seconds is not None and waited >= args.seconds:
                break
    finally:
        close_session(session)
    return 0
