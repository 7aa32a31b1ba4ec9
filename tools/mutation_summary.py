"""
Summarise a `make mutate` run (mutmut 3): kill rate per module and overall, and the survivors.

Reads ``mutants/**/*.py.meta`` (mutmut's results). Mutants named in ``docs/testing.md`` (in
backquotes) are the ones accepted there as equivalent or harmless, each with its reason; the
score is over the others. Prints a Markdown table for the docs, then every survivor not
listed there, then the names listed there that are no longer survivors (killed now, or
renumbered by a change of their function: mutmut numbers the mutants of a function in order).
Exits 1 if the score is below the target (90 %).

Usage: ``tools/mutation_summary.py [ROOT [DOCS]]``: ROOT holds ``mutants/`` (default: the
working directory), DOCS is the page with the accepted names (default: ROOT's
``docs/testing.md``; give this tree's page to summarise a run made in another clone).
"""
import json
from pathlib import Path
import re
import sys

TARGET = 90.0
KILLED = {1, 3, 36, 24, -24, 152, 255}          # killed, or the tests hung (mutmut: timeout)
# mutmut's other codes: 0 survived, 33 or 5 no test covers it, 34 skipped, None not run
NAME = re.compile(r'`(sea_adrc_ros\.[^`\s]+__mutmut_\d+)`')


def main(root='.', docs=None):
    root = Path(root)
    docs = Path(docs) if docs else root / 'docs' / 'testing.md'
    accepted = set(NAME.findall(docs.read_text())) if docs.exists() else set()
    rows, unexplained, alive_all = [], [], set()
    totals = [0, 0, 0, 0, 0, 0]
    for meta in sorted((root / 'mutants').rglob('*.py.meta')):
        codes = json.loads(meta.read_text())['exit_code_by_key']
        if not codes:
            continue
        module = str(meta.relative_to(root / 'mutants'))[:-len('.meta')]
        checked = {k: c for k, c in codes.items() if c is not None}   # None: not run
        killed = sum(1 for c in checked.values() if c in KILLED)
        timeouts = sum(1 for c in checked.values() if c in KILLED - {1, 3})
        alive = sorted(k for k, c in checked.items() if c not in KILLED)
        alive_all.update(alive)
        equivalent = [k for k in alive if k in accepted]
        unexplained += [(k, checked[k]) for k in alive if k not in accepted]
        scored = len(checked) - len(equivalent)
        row = (len(codes), len(codes) - len(checked), killed, timeouts, len(equivalent), scored)
        rows.append((module, *row))
        totals = [a + b for a, b in zip(totals, row)]
    print('| module | mutants | not run | killed (timeouts) | accepted survivors '
          '| other survivors | kill rate of the non-accepted |')
    print('|---|---:|---:|---:|---:|---:|---:|')
    for module, n, not_run, killed, timeouts, equivalent, scored in rows:
        rate = f'{100.0 * killed / scored:.1f} %' if scored else '–'      # '–': none run
        print(f'| `{module}` | {n} | {not_run} | {killed} ({timeouts}) | {equivalent} '
              f'| {scored - killed} | {rate} |')
    n, not_run, killed, timeouts, equivalent, scored = totals
    score = 100.0 * killed / max(scored, 1)
    print(f'| **all** | {n} | {not_run} | {killed} ({timeouts}) | {equivalent} '
          f'| {scored - killed} | **{score:.1f} %** |')
    print(f'\nkilled {killed} of {n - not_run} run ({100.0 * killed / max(n - not_run, 1):.1f} %);'
          f' over the non-accepted {score:.1f} % (target {TARGET:g} %)')
    if unexplained:
        print(f'\n{len(unexplained)} survivors not accepted in docs/testing.md '
              f'(exit code 0: survived, 33: no test covers it):')
        for name, code in unexplained:
            print(f'  {name}  [{code}]')
    stale = sorted(accepted - alive_all)
    if stale and rows:
        print(f'\n{len(stale)} names accepted in docs/testing.md are not survivors of this run '
              f'(killed now, not run, or renumbered):')
        for name in stale:
            print(f'  {name}')
    return 0 if score >= TARGET else 1


if __name__ == '__main__':
    sys.exit(main(*sys.argv[1:]))
