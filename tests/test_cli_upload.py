"""cli/upload.py: Ctrl-C reaches the upload whichever thread the system hands the signal to."""

from __future__ import annotations

import subprocess
import sys
import textwrap

SCRIPT = textwrap.dedent(
    """
    import asyncio, signal, threading, time
    from uavmission.cli.upload import until_interrupted

    async def forever():
        await asyncio.Event().wait()  # nothing scheduled: the loop sleeps in select until a descriptor wakes it

    def ctrl_c_to_this_thread():
        time.sleep(0.5)
        signal.pthread_kill(threading.get_ident(), signal.SIGINT)  # as the system may pick a MAVSDK thread
        time.sleep(30)

    threading.Thread(target=ctrl_c_to_this_thread, daemon=True).start()
    try:
        asyncio.run(until_interrupted(forever()))
    except KeyboardInterrupt:
        print("interrupted")
    """
)


def test_ctrl_c_delivered_to_another_thread_interrupts_the_upload() -> None:
    """A SIGINT that the system delivers to a thread other than the main one (MAVSDK runs several) ends the
    work with KeyboardInterrupt: the loop hears it through its wakeup descriptor. With Python's own handler
    (plain asyncio.run) the loop would sleep on until something else woke it: here, for ever."""
    done = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, timeout=20)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "interrupted"
