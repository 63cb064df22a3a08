"""Start franka-sim's server on one loopback address (run by franka-sim's own Python).

Usage: ``<python of franka-sim's venv> _franka_sim_server.py HOST [--no-enforce]``.

This file imports nothing of ftc_pin: franka-sim pins numpy 1.26 and mujoco < 3.3
and lives in a virtual environment of its own. Its server class takes the host to
bind; its UDP state socket is left unbound by franka-sim (the kernel would bind
it to 0.0.0.0 on the first send), so every UDP socket of this process is bound
to HOST when it is created.
"""

import socket
import sys


def main() -> None:
    host = sys.argv[1]
    enforce = "--no-enforce" not in sys.argv[2:]
    original = socket.socket

    class LoopbackSocket(original):
        def __init__(self, family=socket.AF_INET, type=socket.SOCK_STREAM, *args, **kwargs):
            super().__init__(family, type, *args, **kwargs)
            if family == socket.AF_INET and type == socket.SOCK_DGRAM:
                self.bind((host, 0))

    socket.socket = LoopbackSocket
    from franka_sim.franka_sim_server import FrankaSimServer

    server = FrankaSimServer(
        host=host,
        enable_gripper=False,
        enforce_motion_limits=enforce,
        enforce_comm_constraints=False,
    )
    print(f"READY {host}", flush=True)
    try:
        server.start()
    finally:
        server.stop()


if __name__ == "__main__":
    main()
