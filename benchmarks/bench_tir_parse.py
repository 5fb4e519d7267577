"""Time of ``read_tir`` on adversarial lines, in ms per 10 kB of file.

Each case is the MF 6.1 sample file followed by one adversarial line of about 40 kB (the
kinds that made the old regular-expression reader hang: a long number ending in a letter,
a section header padded with spaces, long table rows and keys). The figure is the median
of ``--repeat`` reads divided by the file size in units of 10 kB; the project's target
is <= 50 ms per 10 kB on every case (BENCHMARKS.md, "`.tir` parsing"). A refused file (``TirFormatError``) counts like a
read one: the time until the answer is what matters.

    python benchmarks/bench_tir_parse.py [--repeat 5] [--size-kb 40]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
import warnings
from pathlib import Path

from tirenet.tire.tir import SAMPLE_TIR_61, TirFormatError, TirWarning, read_tir

#: The project's target [ms per 10 kB].
TARGET_MS_PER_10KB = 50.0


def cases(n: int) -> dict[str, str]:
    """Adversarial lines of about ``n`` characters, by name."""
    half = n // 2
    return {
        "digits then a letter (PCX1)": "PCX1 = " + "1" * n + "x",
        "digits then a letter (unused key)": "ROAD_X = " + "1" * n + "x",
        "digits, dot, digits, letter": "PCX1 = " + "1" * half + "." + "1" * half + "e",
        "padded section header": "[" + " " * half + "MODEL" + " " * half + "]x",
        "unclosed section header": "[" + " " * half + "A" + " " * half,
        "long table header": "{" + "a " * half,
        "long numeric row + letter": "1 " * half + "x",
        "long key": "K" * n + " = 1",
        "equals signs": "=" * n,
        "quote and dollars": "MASS = '" + "$" * n,
        "exponent run": "PCX1 = 1" + "e" * n,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--size-kb", type=float, default=40.0)
    args = parser.parse_args()
    base = SAMPLE_TIR_61.read_text(encoding="latin-1")
    worst = 0.0
    with tempfile.TemporaryDirectory() as tmp:
        for name, line in cases(int(args.size_kb * 1000)).items():
            path = Path(tmp) / "adversarial.tir"
            path.write_text(base + line + "\n", encoding="latin-1")
            size = path.stat().st_size
            times = []
            for _ in range(args.repeat):
                start = time.perf_counter()
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", TirWarning)
                    try:
                        read_tir(path)
                    except TirFormatError:
                        pass
                times.append(time.perf_counter() - start)
            per10 = statistics.median(times) * 1e3 / (size / 10_000)
            worst = max(worst, per10)
            print(f"{name:<36} {size / 1000:7.1f} kB  {per10:7.3f} ms per 10 kB")
    verdict = "meets" if worst <= TARGET_MS_PER_10KB else "MISSES"
    print(f"worst case: {worst:.3f} ms per 10 kB ({verdict} the target of "
          f"{TARGET_MS_PER_10KB:g} ms per 10 kB)")


if __name__ == "__main__":
    main()
