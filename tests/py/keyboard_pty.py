"""Drive `hand-controller --keyboard` in a pseudo-terminal, as an operator
at a keyboard would: KEYS is a list of "SECONDS:KEY" (KEY is one character,
or "esc"), sent at those times after start; an item "?:TEXT" holds every
later key until the screen shows TEXT (at most WAIT_LIMIT seconds; a
timeout is printed), so a key that depends on an answer (the bridge's new
parameters on the panel) does not race a loaded machine. The output is fed all along
(a child writing to a full pty would block) into a VT100 emulator (pyte);
every distinct screen it showed is appended to SCREEN_FILE, separated by
form feeds, so a test reads what the operator saw.

  keyboard_pty.py SCREEN_FILE HAND_CONTROLLER_BIN -- ARGS... -- KEYS...
"""
import fcntl
import os
import pty
import select
import struct
import sys
import termios
import time

import pyte

WAIT_LIMIT = 10.0


def main():
    screen_file, binary = sys.argv[1], sys.argv[2]
    rest = sys.argv[3:]
    first = rest.index("--")
    second = rest.index("--", first + 1)
    args, keys = rest[first + 1:second], rest[second + 1:]
    plan = []
    for k in keys:
        t, key = k.split(":", 1)
        if t == "?":
            plan.append((None, key))
        else:
            plan.append((float(t), "\x1b" if key == "esc" else key))
    pid, fd = pty.fork()
    if pid == 0:
        os.execv(binary, [binary] + args)
    fcntl.ioctl(fd, termios.TIOCSWINSZ, struct.pack("HHHH", 40, 130, 0, 0))
    screen = pyte.Screen(130, 40)
    stream = pyte.ByteStream(screen)
    shown = []
    start = time.time()
    last = max(t for t, _ in plan if t is not None)
    deadline = start + last + 3.0
    waiting_since = None
    while time.time() < deadline:
        now = time.time() - start
        while plan:
            t, key = plan[0]
            if t is None:
                text = "\n".join(screen.display)
                if waiting_since is None:
                    waiting_since = time.time()
                if key in text:
                    plan.pop(0)
                    waiting_since = None
                    continue
                if time.time() - waiting_since > WAIT_LIMIT:
                    print("timed out waiting for", repr(key), flush=True)
                    plan.pop(0)
                    waiting_since = None
                    continue
                # Keep reading the screen; later keys that fell due meanwhile go at once.
                deadline = max(deadline, time.time() + 3.0)
                break
            if t > now:
                break
            os.write(fd, plan.pop(0)[1].encode())
        r, _, _ = select.select([fd], [], [], 0.02)
        if r:
            try:
                chunk = os.read(fd, 65536)
            except OSError:
                break
            if not chunk:
                break
            stream.feed(chunk)
            text = "\n".join(screen.display)
            if not shown or shown[-1] != text:
                shown.append(text)
    try:
        _, status = os.waitpid(pid, os.WNOHANG)
    except ChildProcessError:
        status = 0
    with open(screen_file, "w") as f:
        f.write("\f".join(shown))
    print("exit", status, flush=True)


main()
