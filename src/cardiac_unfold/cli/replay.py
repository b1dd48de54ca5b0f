"""``cardiac-unfold replay TRACE.csv --to HOST:PORT``: send a trace over OpenIGTLink."""

from __future__ import annotations

import sys

from cardiac_unfold.cli._common import formatter
from cardiac_unfold.cli.serve import parse_hostport

HELP = """\
Send a recorded position trace over OpenIGTLink at its recorded rate.

TRACE.csv has header x,y,z (mm) and optional id (device name, default 'trace') and t (seconds);
rows are sent at their t (relative to the first row) divided by --speed, or at --rate per second
when there is no t. Each row is one message (--kind TRANSFORM, POSITION or POINT) to HOST:PORT,
e.g. a 'cardiac-unfold serve' or any OpenIGTLink server (3D Slicer's OpenIGTLinkIF).

example:
  printf 'id,t,x,y,z\\ncath1,0.00,10,2,30\\ncath1,0.02,10.5,2,30\\n' > trace.csv
  cardiac-unfold replay trace.csv --to 127.0.0.1:18944
  cardiac-unfold replay trace.csv --to 127.0.0.1:18944 --speed 4 --kind POSITION
"""


def add_parser(sub):
    p = sub.add_parser("replay", help="send a recorded trace over OpenIGTLink",
                       description=HELP, formatter_class=formatter)
    p.add_argument("trace", metavar="TRACE.csv", help="CSV with x,y,z[,id,t]")
    p.add_argument("--to", metavar="HOST:PORT", required=True, help="OpenIGTLink server")
    p.add_argument("--speed", type=float, default=1.0, help="time factor (default 1: as recorded)")
    p.add_argument("--rate", type=float, default=50.0, metavar="HZ",
                   help="positions per second when the trace has no t (default 50)")
    p.add_argument("--kind", default="TRANSFORM", choices=("TRANSFORM", "POSITION", "POINT"),
                   help="message type (default TRANSFORM)")
    return p


def run(args) -> int:
    from cardiac_unfold.live.replay import read_trace, replay

    host, port = parse_hostport(args.to, "--to")
    trace = read_trace(args.trace, rate_hz=args.rate)
    n = replay(trace, host, port, speed=args.speed, kind=args.kind)
    print(f"sent {n} positions to {host}:{port}", file=sys.stderr)
    return 0
