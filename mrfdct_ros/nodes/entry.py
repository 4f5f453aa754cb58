"""Console entry points of the node executables: a Ctrl-C while a node starts ends it cleanly.

Importing a node's module (rclpy, numpy, scipy, the interfaces) takes two to three seconds on
this 2-core machine. A SIGINT in that time (Ctrl-C on `ros2 launch` reaches every node, and
launch then sends each a SIGINT of its own) ended the process with a KeyboardInterrupt
traceback and exit code -2, which launch reports as "process has died"; so did the second
SIGINT when it came while the process was already exiting. These entry points install the
handler before anything heavy is imported (it sets STOP, which run_nodes checks before rclpy
starts and its own handler sets later) and ignore signals once the node has stopped.
"""

from __future__ import annotations

import importlib
import signal
import threading

__all__ = ['STOP', 'composed', 'dmdc_identifier', 'driver', 'excitation', 'plant',
           'shift_scheduler', 'torque_controller']


# Set by SIGINT or SIGTERM from the first moment: run_nodes stops on it (and installs its own
# handler setting it), so a Ctrl-C during the imports ends the process once they are done,
# cleanly, before anything starts.
STOP = threading.Event()


def _request_stop(signum, frame):
    # Only a flag: an exception raised from a signal handler lands wherever the import
    # happens to be, and inside importlib's module-lock callbacks it was swallowed ("Exception
    # ignored in ... _get_module_lock", with a traceback) and the start-up went on. Leaving at
    # once with os._exit instead made launch lose track of its children ("Unknown child
    # process pid ..., will report returncode 255": process has died) 2 times in 25.
    STOP.set()


def _run(module: str, args=None):
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, _request_stop)
    try:
        # run_nodes returns at once if STOP was set meanwhile: nothing has started then
        return importlib.import_module(f'mrfdct_ros.nodes.{module}').main(args)
    finally:
        # Python puts back the default handlers as it shuts down (not an ignored signal), and
        # tearing down DDS takes a moment: launch's second SIGINT, landing then, killed the
        # process (exit code -2) after a clean stop.
        for signum in (signal.SIGINT, signal.SIGTERM):
            signal.signal(signum, signal.SIG_IGN)


def _entry(module: str):
    def main(args=None):
        return _run(module, args)

    main.__name__ = main.__qualname__ = module
    main.__doc__ = f'`ros2 run mrfdct_ros {module}`.'
    return main


plant = _entry('plant')
driver = _entry('driver')
torque_controller = _entry('torque_controller')
shift_scheduler = _entry('shift_scheduler')
dmdc_identifier = _entry('dmdc_identifier')
excitation = _entry('excitation')
composed = _entry('composed')
