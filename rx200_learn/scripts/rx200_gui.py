"""rx200-gui: the Armlab paper's GUI as a web page, for the simulated and the real arm.

    rx200-gui --host=127.0.0.1 --port=8000 [--backend=sim|real] [--task=click_to_grab --level=2 --seed=0]
              [--camera_width=1280 --camera_height=720 --fps=10 --speed=1.0 --output_dir=outputs/gui]

The work is done in ``rx200_learn.gui.server``.
"""

from __future__ import annotations

import sys
import threading

from rx200_learn.errors import RX200Error, fail, parse_config
from rx200_learn.gui.controller import GuiConfig
from rx200_learn.gui.server import Panel
from rx200_learn.stops import shielded, stops_as_ctrl_c


def main(argv=None) -> int:
    cfg = parse_config("rx200-gui", GuiConfig, argv)
    if not 0 <= cfg.port <= 65535:  # checked again by the Controller; the port is bound before it is made
        return fail("rx200-gui", f"--port must be in 0..65535 (0: any free port), got {cfg.port}")
    try:
        panel = Panel(cfg)
    except OSError as exc:
        print(f"rx200-gui: cannot listen on {cfg.host}:{cfg.port}: {exc}. Pick another --port (0 = any free).",
              file=sys.stderr)
        return 2
    except RX200Error as exc:
        return fail("rx200-gui", exc)
    c = panel.controller
    if c.backend_error:
        print(f"rx200-gui: {c.backend_error}", file=sys.stderr)
    print(f"rx200-gui: {c.backend.name} backend; open {panel.url}/ (Ctrl-C to quit)", flush=True)
    try:
        with stops_as_ctrl_c():  # SIGTERM and SIGHUP stop the panel as Ctrl-C does
            threading.Event().wait()
    except KeyboardInterrupt:
        pass
    finally:
        with shielded("rx200-gui"):  # the arm's safe stop runs to its end
            print("rx200-gui: stopping", flush=True)
            panel.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
