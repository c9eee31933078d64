"""harness.perf interrupts: the section's table, a row per (command, exit status), and its count of lost Ctrl-Cs."""
from harness.perf import interrupts


def test_the_section_counts_each_commands_exits_and_says_how_many_were_lost(monkeypatch):
    seen: list[list[str]] = []
    answers = iter([(130, "interrupted"), (0, ""), (130, "interrupted"), (130, "interrupted")])

    def one_try(command, results):
        seen.append(command)
        return next(answers)

    monkeypatch.setattr(interrupts, "ctrl_c_after_first_line", one_try)
    lines: list[str] = []
    found = interrupts.interrupts_section(2, lines.append)
    assert [c[0] for c in seen] == ["harness.tune", "harness.tune", "harness.train", "harness.train"]
    tune, train = (f"python -m {' '.join(c)}" for c in interrupts.COMMANDS)
    assert found == {tune: {130: 1, 0: 1}, train: {130: 2}}
    assert f"| `{tune}` | 0 | 1 | (none) |" in lines and f"| `{train}` | 130 | 2 | interrupted |" in lines
    assert lines[-1] == f"Lost (exit 0): `{tune}` 1 of 2; `{train}` 0 of 2."
