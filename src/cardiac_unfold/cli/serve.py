"""``cardiac-unfold serve UNFOLD``: live navigation on the unfold (extra ``live``)."""

from __future__ import annotations

import sys
import warnings

from cardiac_unfold.cli._common import formatter, load
from cardiac_unfold.errors import OptionError, require
from cardiac_unfold.mesh import CardiacUnfoldWarning

HELP = """\
Serve live device positions on the 2D map of an unfold.

Receives OpenIGTLink TRANSFORM, POSITION and POINT messages on 127.0.0.1:P (device name =
catheter or lead id), maps each position onto UNFOLD (nearest surface point, distance to the wall
in mm, in-contact flag, AHA segment on a bull's-eye) and serves on 127.0.0.1:H:
  /            the map with live markers, trails and distance-to-wall readout; a click shows the
               3D point (mm) and can send it back over OpenIGTLink as a POINT (a target)
  /api/state   {"devices": {NAME: {x,y,z,u,v,distance_mm,face,t,received,...}}, "dropped": N}
  /ws          WebSocket: every mapped position as it arrives; clients may send positions as
               JSON {"device": ID, "x": .., "y": .., "z": ..} (or a list of them)
Prints 'serving http://127.0.0.1:H igtl 127.0.0.1:P' when ready; SIGINT/SIGTERM stop it.
Port 0 picks a free port (the line says which). Malformed or oversized messages are dropped and
counted ("dropped"), never fatal.

example:
  cardiac-unfold la la.vtp -o la_unfold.vtp --layout standard
  cardiac-unfold serve la_unfold.vtp --igtl-port 18944 --http-port 8080 &
  cardiac-unfold replay tips.csv --to 127.0.0.1:18944      # then open http://127.0.0.1:8080
  cardiac-unfold serve lv_be.vtp --igtl-connect 127.0.0.1:18944   # a PLUS / Slicer server
"""


def parse_hostport(text: str, what: str) -> tuple[str, int]:
    host, _, port = text.rpartition(":")
    try:
        p = int(port)
    except ValueError:
        p = -1
    if not host or not 0 < p < 65536:
        raise OptionError(f"{what} {text!r} is not HOST:PORT (a port 1-65535)")
    return host, p


def _port(text: str) -> int:
    import argparse

    try:
        p = int(text)
    except ValueError:
        p = -1
    if not 0 <= p < 65536:
        raise argparse.ArgumentTypeError(f"{text!r} is not a port 0-65535 (0: any free port)")
    return p


def add_parser(sub):
    p = sub.add_parser("serve", help="live device positions on the map (OpenIGTLink, browser)",
                       description=HELP, formatter_class=formatter)
    p.add_argument("unfold", metavar="UNFOLD", help="output of 'la' or 'lv'")
    p.add_argument("--igtl-port", type=_port, default=18944, metavar="P",
                   help="OpenIGTLink server port (default 18944, the OpenIGTLink port; 0: free)")
    p.add_argument("--http-port", type=_port, default=8080, metavar="H",
                   help="HTTP/WebSocket port (default 8080; 0: free)")
    p.add_argument("--host", default="127.0.0.1",
                   help="address to bind (default 127.0.0.1; anything else warns)")
    p.add_argument("--igtl-connect", metavar="HOST:PORT", default=None,
                   help="also connect to a tracker's OpenIGTLink server; reconnects when it drops")
    p.add_argument("--devices", metavar="ID,...", default=None,
                   help="accept only these device names (others are reported once and ignored)")
    p.add_argument("--contact-mm", type=float, default=3.0, metavar="D",
                   help="positions within D mm of the wall are 'in contact' (default 3)")
    p.add_argument("--scalar", metavar="NAME", default=None,
                   help="point array shown as the colour layer (default: de_sd, bipolar_mV, ...)")
    p.add_argument("--map-array", metavar="NAME", default=None,
                   help="point array holding the 2D map (default: uv, else bullseye)")
    p.add_argument("--max-message-bytes", type=int, default=64 * 1024, metavar="N",
                   help="OpenIGTLink bodies larger than N bytes are dropped (default 65536)")
    return p


def run(args) -> int:
    require("aiohttp", "live", "the live server")
    from cardiac_unfold.live.mapper import LiveMapper
    from cardiac_unfold.live.server import ServerOptions, serve_forever

    connect = parse_hostport(args.igtl_connect, "--igtl-connect") if args.igtl_connect else None
    if args.max_message_bytes < 64:
        raise OptionError(f"--max-message-bytes {args.max_message_bytes}; expected at least 64")
    devices = None
    if args.devices is not None:
        devices = frozenset(d.strip() for d in args.devices.split(",") if d.strip())
        if not devices:
            raise OptionError("--devices is empty; give device names separated by commas")
    if args.host not in ("127.0.0.1", "localhost", "::1"):
        print(f"warning: binding {args.host}: the server is reachable beyond this machine and has"
              " no authentication", file=sys.stderr, flush=True)
    mapper = LiveMapper(load(args.unfold), map_array=args.map_array,
                        contact_mm=args.contact_mm, scalar=args.scalar)
    opts = ServerOptions(host=args.host, igtl_port=args.igtl_port, http_port=args.http_port,
                         igtl_connect=connect, devices=devices, max_body=args.max_message_bytes)
    with warnings.catch_warnings():
        warnings.simplefilter("default", CardiacUnfoldWarning)
        try:
            serve_forever(mapper, opts)
        except OSError as exc:
            raise OptionError(
                f"cannot listen on {args.host} ports {args.igtl_port}/{args.http_port}:"
                f" {exc.strerror or exc}; choose other ports (--igtl-port, --http-port, 0 = free)"
            ) from None
    return 0
