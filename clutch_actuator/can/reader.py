# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Wake on frame arrival: a thread that waits in ``bus.recv(timeout)`` and hands the frames over.

No ROS here. A node that polls its bus on a timer reacts to a frame only at
its next poll (0.25 ms late on average at a 0.5 ms poll, and each poll costs
a wake-up of the process whether a frame came or not). :class:`FrameReader`
instead blocks in python-can's ``recv`` on its own thread and, for each frame,
queues it and calls ``wake`` (from its thread; at most once until the
consumer has taken what was queued). The consumer (the can backend, on the
node's executor) takes the queue with :meth:`FrameReader.take` and does all
the decoding, state and failure handling itself, exactly as it does for
frames it polled: the thread only moves frames.

* Each item is ``(bus, frame)`` or ``(bus, exception)``: a failed ``recv`` is
  handed over as well (the consumer counts it, and a lost connection closes
  and reopens the bus), then the thread pauses :data:`ERROR_PAUSE` so a dead
  bus does not spin it. Items of a bus the consumer has closed meanwhile are
  for the consumer to drop (it compares the bus).
* ``get_bus()`` is asked for the bus before every ``recv``: while it returns
  None (the bus is closed, a reopen is pending) the thread waits.
* :meth:`FrameReader.stop` sets a flag and joins the thread for at most
  ``join_timeout``; one ``recv`` waits at most ``recv_timeout``, so the thread
  ends within about that. It is a daemon thread: a ``recv`` that never returns
  (a broken interface) cannot hold the process at exit.
* A consumer that stops taking (its executor stalled) loses nothing until
  :data:`MAX_QUEUED` items wait; beyond, frames are dropped and counted.

python-can's socketcand client: a ``recv`` with a timeout waits in ``select``
on the socket and returns every frame of one TCP read one by one (the rest
from its buffer, without waiting); sending from another thread while the
reader waits is safe (the socket is full duplex, the client's buffers are
touched by ``recv`` only). A socket closed under a waiting ``select`` makes
the next ``recv`` fail (``ValueError`` or ``OSError``): that item belongs to
the closed bus and is dropped by the consumer.
"""

from collections import Counter, deque
import threading

RECV_TIMEOUT = 0.05
"""Longest wait [s] of one ``recv``: bounds how long :meth:`FrameReader.stop` waits."""
JOIN_TIMEOUT = 1.0
"""Longest wait [s] of :meth:`FrameReader.stop` for the thread to end."""
ERROR_PAUSE = 0.01
"""Pause [s] after a failed ``recv`` before the next one."""
IDLE_WAIT = 0.01
"""Wait [s] between looks at ``get_bus()`` while there is no bus."""
MAX_QUEUED = 100000
"""Most items waiting for the consumer (20 s of a 1 kHz device sending five frames a
sample); beyond, frames are dropped and counted."""


class FrameReader:
    """
    A daemon thread receiving from ``get_bus()`` into a queue; ``wake()`` after each frame.

    :param get_bus: callable returning the bus to read now, or None (none open)
    :param wake: callable, called on the reader's thread when items wait and no wake-up
        is outstanding (the consumer's :meth:`take` ends the outstanding one)
    :param recv_timeout: longest wait of one ``recv`` [s]
    :param name: the thread's name
    """

    def __init__(self, get_bus, wake, recv_timeout=RECV_TIMEOUT, name='can_reader'):
        """Create the reader, not started."""
        self.get_bus = get_bus
        self.wake = wake
        self.recv_timeout = float(recv_timeout)
        self.name = name
        self.queue = deque()
        self.stats = Counter()
        self._stop = threading.Event()
        self._woken = False
        self.thread = None

    @property
    def running(self):
        """Return True while the thread runs."""
        return self.thread is not None and self.thread.is_alive()

    def start(self):
        """Start the thread (once; a stopped reader starts again)."""
        if self.running:
            return
        self._stop.clear()
        self.thread = threading.Thread(target=self._run, name=self.name, daemon=True)
        self.thread.start()

    def stop(self, join_timeout=JOIN_TIMEOUT):
        """
        Stop the thread; return True if it ended within ``join_timeout`` [s].

        Items still queued stay for :meth:`take`.
        """
        self._stop.set()
        thread = self.thread
        if thread is None or thread is threading.current_thread():
            return True
        thread.join(join_timeout)
        if thread.is_alive():
            self.stats['stop_timeouts'] += 1
            return False
        self.thread = None
        return True

    def take(self):
        """Return every queued ``(bus, frame or exception)``, oldest first (consumer side)."""
        self._woken = False
        queue = self.queue
        items = []
        while queue:
            items.append(queue.popleft())
        return items

    def pump(self, timeout):
        """
        Receive once (waiting at most ``timeout`` [s]) and queue what came.

        The body of the thread's loop; a test calls it directly, with made-up time.

        :return: 'frame', 'error', 'idle' (nothing came) or 'no_bus'
        """
        bus = self.get_bus()
        if bus is None:
            return 'no_bus'
        try:
            message = bus.recv(timeout=timeout)
        except Exception as err:  # a closed socket raises ValueError, not only CanError
            self.stats['errors'] += 1
            self._queue(bus, err)
            return 'error'
        if message is None:
            return 'idle'
        self.stats['frames'] += 1
        self._queue(bus, message)
        return 'frame'

    def _queue(self, bus, item):
        if len(self.queue) >= MAX_QUEUED:
            self.stats['dropped'] += 1
            return
        self.queue.append((bus, item))
        if not self._woken:
            self._woken = True
            self.stats['wakes'] += 1
            try:
                self.wake()
            except Exception:  # the consumer went away (its executor shut down)
                self.stats['wake_errors'] += 1
                self._woken = False

    def _run(self):
        stop = self._stop
        while not stop.is_set():
            outcome = self.pump(self.recv_timeout)
            if outcome == 'no_bus':
                stop.wait(IDLE_WAIT)
            elif outcome == 'error':
                stop.wait(ERROR_PAUSE)


__all__ = ['FrameReader', 'JOIN_TIMEOUT', 'RECV_TIMEOUT']
