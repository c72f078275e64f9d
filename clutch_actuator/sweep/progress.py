# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Progress of a sweep on stderr: cases done / total, rate, ETA, cases not ok.

On a terminal one line is rewritten in place (a carriage return) at most every
``tty_period``; otherwise (a log, CI) a full line is printed every
``log_period`` seconds. The rate counts the cases finished in this run only
(a resumed sweep's earlier cases took no time now).
"""

import sys
import time


def duration(seconds):
    """Format a duration as 1h02m, 3m05s or 42s."""
    if seconds is None:
        return '?'
    seconds = int(round(seconds))
    if seconds >= 3600:
        return f'{seconds // 3600}h{seconds % 3600 // 60:02d}m'
    if seconds >= 60:
        return f'{seconds // 60}m{seconds % 60:02d}s'
    return f'{seconds}s'


class Progress:
    """A progress line for ``total`` cases of which ``skipped`` were done before."""

    def __init__(self, total, skipped=0, stream=None, clock=time.monotonic, tty=None,
                 tty_period=0.2, log_period=5.0, prog='sweep'):
        """
        Start counting.

        :param total: cases of the sweep
        :param skipped: cases finished by an earlier run (resume)
        :param stream: where to write (default: sys.stderr)
        :param clock: monotonic time source
        :param tty: whether the stream is a terminal (default: stream.isatty())
        """
        self.stream = sys.stderr if stream is None else stream
        self.total, self.skipped, self.done, self.not_ok = total, skipped, 0, 0
        self.clock = clock
        self.start = clock()
        self.tty = self.stream.isatty() if tty is None else tty
        self.period = tty_period if self.tty else log_period
        self.last = None
        self.prog = prog

    def note(self, text):
        """Print one line of information (engine, dashboard) above the progress line."""
        if self.tty and self.last is not None:
            self.stream.write('\r\033[K')
        self.stream.write(f'{self.prog}: {text}\n')
        self.stream.flush()
        self.last = None

    def add(self, row):
        """Count one finished case."""
        self.done += 1
        if row.get('status') != 'ok':
            self.not_ok += 1

    def line(self):
        """Return the progress line."""
        elapsed = self.clock() - self.start
        finished = self.skipped + self.done
        rate = self.done / elapsed if elapsed > 0 and self.done else None
        left = self.total - finished
        eta = left / rate if rate else None
        share = 100.0 * finished / self.total if self.total else 100.0
        rate_text = f'{rate:.2f} cases/s' if rate else '- cases/s'
        return (f'{self.prog}: {finished}/{self.total} cases ({share:.0f} %), {rate_text}, '
                f'ETA {duration(eta) if left else "0s"}, elapsed {duration(elapsed)}, '
                f'{self.not_ok} not ok')

    def tick(self, force=False):
        """Write the line if its period passed (or ``force``)."""
        now = self.clock()
        if not force and self.last is not None and now - self.last < self.period:
            return
        self.last = now
        if self.tty:
            self.stream.write('\r\033[K' + self.line())
        else:
            self.stream.write(self.line() + '\n')
        self.stream.flush()

    def finish(self):
        """Write the final line (and end the terminal line)."""
        self.tick(force=True)
        if self.tty:
            self.stream.write('\n')
            self.stream.flush()
