"""The demo's live view: a ``rich`` panel on a terminal, plain lines everywhere else (pipes, logs, CI)."""
from __future__ import annotations

import sys
import time
from typing import Callable, TextIO

from rich.console import Console, Group
from rich.live import Live
from rich.panel import Panel
from rich.table import Table
from rich.text import Text

from hubot.observer import View

STATUS_PERIOD_S = 10.0  # plain output: one status line this often


def _phase(v: View) -> str:
    if not v.truth_gesture:
        return "no gesture (hand down or walking)"
    return f"{v.truth_gesture}  ({100 * (v.truth_phase or 0):.0f} % drawn)"


def _recognition(v: View) -> str:
    r = v.recognition
    if not r:
        return "nothing recognised yet"
    qe = f", quantisation error {r['quantisation_error']}" if r.get("quantisation_error") is not None else ""
    return f"node {r.get('node')} ({r.get('status')}) for {r.get('gesture') or 'a gesture'}{qe}"


def status_line(v: View) -> str:
    """One plain line with everything the panel shows."""
    learned = ", ".join(f"{g}->{'/'.join(map(str, n))}" for g, n in v.learned.items()) or "none"
    return (f"[{v.elapsed_s:5.0f} s] mode {v.mode}, behaviour {v.behaviour}{', E-STOP' if v.estop else ''}; "
            f"person draws: {_phase(v)}; robot: {_recognition(v)}; {v.planning}; "
            f"camera {v.camera_fps:.0f} fps, sensing {v.sensing_fps:.0f} fps; learned {learned}")


def render(v: View, title: str) -> Panel:
    """The panel a person reads at a glance."""
    grid = Table.grid(padding=(0, 2))
    grid.add_column(style="bold cyan", no_wrap=True)
    grid.add_column()
    grid.add_row("mode / behaviour", f"{v.mode} / [bold]{v.behaviour}[/bold]" + ("  [red]E-STOP[/red]" if v.estop else ""))
    grid.add_row("person draws (sim's truth)", _phase(v) + ("" if v.person_visible else "  [dim](hand out of view)[/dim]"))
    grid.add_row("robot recognises", _recognition(v))
    grid.add_row("planning / playing", v.planning)
    grid.add_row("frame rate", f"camera {v.camera_fps:.0f} fps, sensing {v.sensing_fps:.0f} fps"
                 + ("  hand found" if v.hand_found else "  [dim]no hand[/dim]"))
    table = Table(title="gestures (sim's name) -> SOM nodes", expand=True, show_edge=False)
    table.add_column("gesture")
    table.add_column("learned as node")
    table.add_column("answered with node")
    for g in sorted(set(v.learned) | set(v.answered)):
        table.add_row(g, " ".join(map(str, v.learned.get(g, []))) or "-", " ".join(map(str, v.answered.get(g, []))) or "-")
    story = Text("\n".join(v.story[-8:]) or "waiting for the first event ...", style="dim")
    return Panel(Group(grid, table, Panel(story, title="what happened")), title=f"{title}  [{v.elapsed_s:.0f} s]")


class LiveView:
    """Draws ``snapshot()`` four times a second on a TTY; else prints story lines and a status line every 10 s."""

    def __init__(self, snapshot: Callable[[], View], title: str = "hubot demo", stream: TextIO | None = None,
                 force_plain: bool = False) -> None:
        self.snapshot, self.title = snapshot, title
        self.stream = stream or sys.stdout
        self.tty = self.stream.isatty() and not force_plain
        self._live: Live | None = None
        self._last_status = 0.0

    def __enter__(self) -> "LiveView":
        if self.tty:
            self._live = Live(render(self.snapshot(), self.title), console=Console(file=self.stream),
                              refresh_per_second=4, transient=False)
            self._live.__enter__()
        return self

    def line(self, text: str) -> None:
        """A story sentence: printed as a line when plain; on a TTY it shows in the panel."""
        if not self.tty:
            print(f"hubot demo: {text}", file=self.stream, flush=True)

    def say(self, text: str) -> None:
        """A message for both modes (start-up, the end)."""
        if self._live is not None:
            self._live.console.print(text)
        else:
            print(f"hubot demo: {text}", file=self.stream, flush=True)

    def tick(self) -> None:
        now = time.monotonic()
        if self._live is not None:
            self._live.update(render(self.snapshot(), self.title))
        elif now - self._last_status >= STATUS_PERIOD_S:
            self._last_status = now
            print(f"hubot demo: {status_line(self.snapshot())}", file=self.stream, flush=True)

    def __exit__(self, *exc: object) -> None:
        if self._live is not None:
            self._live.update(render(self.snapshot(), self.title))
            self._live.__exit__(None, None, None)
            self._live = None
