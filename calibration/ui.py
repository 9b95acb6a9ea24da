"""How the wizard asks: a person at a terminal (rich prompts), or the backend answering itself.

Every question has a proposed answer, shown in brackets; Enter takes it. `AutoAnswers` takes
every proposal, which is what `--auto` means: the steps propose from what they measured, so
on a backend that can measure everything (the sim) nobody needs to answer.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from typing import TypeVar

from rich.console import Console
from rich.prompt import Confirm, FloatPrompt, Prompt
from rich.table import Table

T = TypeVar("T")


class Answers(ABC):
    automatic: bool = False

    def __init__(self, console: Console) -> None:
        self.console = console

    def say(self, text: str) -> None:
        self.console.print(text)

    def table(self, title: str, rows: Sequence[tuple[str, str]]) -> None:
        table = Table(title=title, title_justify="left")
        table.add_column("what")
        table.add_column("value")
        for row in rows:
            table.add_row(*row)
        self.console.print(table)

    @abstractmethod
    def confirm(self, question: str, default: bool = True) -> bool: ...

    @abstractmethod
    def choose(self, question: str, choices: Sequence[str], default: str) -> str: ...

    @abstractmethod
    def number(self, question: str, default: float, low: float, high: float) -> float: ...

    @abstractmethod
    def text(self, question: str, default: str) -> str: ...

    @abstractmethod
    def wait(self, instruction: str) -> None:
        """Tell the person what to do and wait until they say it is done."""

    def parsed(self, question: str, default: str, parse: Callable[[str], T]) -> T:
        """Ask until `parse` accepts the answer; its ValueError is shown as the reason."""
        while True:
            answer = self.text(question, default)
            try:
                return parse(answer)
            except ValueError as exc:
                if self.automatic:
                    raise
                self.say(f"[red]{exc}[/red]")


class TerminalAnswers(Answers):
    """A person at the keyboard; rich's prompts show the proposal and take Enter for it."""

    def confirm(self, question: str, default: bool = True) -> bool:
        return Confirm.ask(question, default=default, console=self.console)

    def choose(self, question: str, choices: Sequence[str], default: str) -> str:
        return Prompt.ask(question, choices=list(choices), default=default, console=self.console)

    def number(self, question: str, default: float, low: float, high: float) -> float:
        while True:
            value = FloatPrompt.ask(f"{question} [{low:g} to {high:g}]", default=default, console=self.console)
            if low <= value <= high:
                return value
            self.say(f"[red]{value:g} is outside [{low:g}, {high:g}][/red]")

    def text(self, question: str, default: str) -> str:
        return Prompt.ask(question, default=default, console=self.console)

    def wait(self, instruction: str) -> None:
        Prompt.ask(f"{instruction}; press Enter when done", default="", show_default=False, console=self.console)


class AutoAnswers(Answers):
    """Takes every proposal; says what it took so the log shows the whole dialogue."""

    automatic = True

    def _took(self, question: str, answer: object) -> None:
        self.console.print(f"{question} [dim]→ {answer}[/dim]")

    def confirm(self, question: str, default: bool = True) -> bool:
        self._took(question, "yes" if default else "no")
        return default

    def choose(self, question: str, choices: Sequence[str], default: str) -> str:
        self._took(question, default)
        return default

    def number(self, question: str, default: float, low: float, high: float) -> float:
        if not low <= default <= high:
            raise ValueError(f"{question}: the proposal {default:g} is outside [{low:g}, {high:g}]")
        self._took(question, f"{default:g}")
        return default

    def text(self, question: str, default: str) -> str:
        self._took(question, default)
        return default

    def wait(self, instruction: str) -> None:
        self._took(instruction, "done")
