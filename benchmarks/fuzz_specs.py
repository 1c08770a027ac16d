"""The spec fuzz of tests/test_spec_fuzz.py at length: many more mutated
shipped specs (default 20 000), counted by outcome, every broken rule
collected (not only the first) with one example each.

The mutations and the rules are the test's own (imported from it). Unlike
the test, a run is random unless --seed is given.

Run: .venv/bin/python benchmarks/fuzz_specs.py [--examples N] [--seed S]
Results go in docs/benchmarks.md.
"""
import argparse
import collections
import sys
import tempfile
import time
from pathlib import Path

from hypothesis import HealthCheck, given, seed as fixed_seed, settings

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from test_spec_fuzz import check, mutants  # noqa: E402


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--examples", type=int, default=20_000)
    parser.add_argument("--seed", type=int, default=None)
    args = parser.parse_args()
    outcomes = collections.Counter()
    broken = {}  # (rule or exception type, where) -> one example
    mutated_sections = collections.Counter()

    with tempfile.TemporaryDirectory() as folder:
        @settings(max_examples=args.examples, deadline=None, database=None,
                  suppress_health_check=list(HealthCheck))
        @given(mutants())
        def run(mutant):
            label, data, mutations = mutant
            for mutation in mutations:
                mutated_sections[str(mutation[1][0])] += 1
            try:
                outcomes[check(data, mutations, Path(folder))] += 1
            except AssertionError as error:
                outcomes["broken rule"] += 1
                text = str(error).replace(folder, "")
                broken.setdefault(("broken rule", f"{mutations[0][1][0]}: {text[:70]}"), (label, mutations, text))
            except Exception as error:  # noqa: BLE001 - what the fuzz looks for
                outcomes[type(error).__name__] += 1
                where = error.__traceback__
                while where.tb_next is not None:
                    where = where.tb_next
                key = (type(error).__name__, f"{where.tb_frame.f_code.co_filename}:{where.tb_lineno}")
                broken.setdefault(key, (label, mutations, f"{type(error).__name__}: {error}"))

        if args.seed is not None:
            run = fixed_seed(args.seed)(run)
        started = time.perf_counter()
        run()
        wall = time.perf_counter() - started

    total = sum(outcomes.values())
    print(f"{total} mutated specs in {wall:.0f} s ({total / wall:.0f}/s)")
    for outcome, count in outcomes.most_common():
        print(f"  {outcome}: {count} ({100 * count / total:.1f} %)")
    print("mutations by section: " + ", ".join(f"{k} {v}" for k, v in mutated_sections.most_common(20)))
    if broken:
        print(f"\n{len(broken)} distinct problems:")
        for (kind, where), (label, mutations, text) in broken.items():
            print(f"- {kind} at {where}\n    {label} after {mutations}\n    {text[:400]}")
    return 1 if broken else 0


if __name__ == "__main__":
    sys.exit(main())
