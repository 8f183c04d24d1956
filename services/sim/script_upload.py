"""What the simulated controller reads from a URScript program sent to port 30003 (pure parsing).

Only what the ur_rtde control script needs: the end of the program (a column-0 `end`), the register offsets
(digits at the start of the line after `# float register offset` / `# int register offset`), and the move-path
waypoints injected after `# inject move path`.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

from services.sim.motion import PathEntry

_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_VECTOR = rf"\[\s*({_NUMBER}(?:\s*,\s*{_NUMBER}){{5}})\s*\]"
_MOVE = re.compile(rf"^\s*(movel|movej)\(\s*p?{_VECTOR}\s*,\s*a\s*=\s*({_NUMBER})\s*,\s*v\s*=\s*({_NUMBER})")
_PROGRESS = re.compile(r"^\s*signal_async_progress\((\d+)\)")


@dataclass
class ScriptProgram:
    name: str
    int_offset: int = 0
    float_offset: int = 0
    path: list[PathEntry] = field(default_factory=list)


def split_programs(buffer: str) -> tuple[list[str], str]:
    """Complete programs (up to and including a column-0 `end` line) and what is left over."""
    programs: list[str] = []
    while True:
        m = re.search(r"^end[ \t]*(?:\r?\n|$)", buffer, re.MULTILINE)
        if m is None or (m.end() == len(buffer) and not buffer.endswith("\n")):
            return programs, buffer
        programs.append(buffer[: m.end()])
        buffer = buffer[m.end() :]


def parse_program(text: str) -> ScriptProgram:
    lines = text.splitlines()
    head = re.match(r"^\s*def\s+(\w+)\s*\(", text)
    program = ScriptProgram(name=head.group(1) if head else "program")
    for i, line in enumerate(lines):
        if "# int register offset" in line and i + 1 < len(lines):
            program.int_offset = _leading_int(lines[i + 1])
        if "# float register offset" in line and i + 1 < len(lines):
            program.float_offset = _leading_int(lines[i + 1])
    if "# inject move path" in text:
        start = next(i for i, line in enumerate(lines) if "# inject move path" in line)
        progress = 0
        for line in lines[start + 1 :]:
            if line.strip() == "end":
                break
            if m := _PROGRESS.match(line):
                progress = int(m.group(1))
            elif m := _MOVE.match(line):
                target = tuple(float(v) for v in m.group(2).split(","))
                program.path.append(PathEntry(m.group(1), target, float(m.group(4)), float(m.group(3)), progress))
    return program


def _leading_int(line: str) -> int:
    m = re.match(r"\s*(\d+)", line)
    return int(m.group(1)) if m else 0
