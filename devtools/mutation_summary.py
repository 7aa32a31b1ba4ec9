"""
Summarise a `make mutate` run (mutmut 3): kill rate per module and overall, and the survivors.

Reads ``mutants/**/*.py.meta`` (mutmut's results). Mutants named in ``docs/testing.md`` (in
backquotes) are the ones accepted there as equivalent or harmless, each with its reason; the
score is over the others. Prints a Markdown table for the docs, then every survivor not
listed there, then the names listed there that are no longer survivors (killed now, or
renumbered by a change of their function: mutmut numbers the mutants of a function in order).
Exits 1 if the score is below the target (90 %).

Usage: ``devtools/mutation_summary.py [ROOT [DOCS]] [--fill-from OLDER ...]``: ROOT holds
``mutants/`` (default: the working directory), DOCS is the page with the accepted names
(default: ROOT's ``docs/testing.md``; give this tree's page to summarise a run made in
another clone). ``--fill-from`` names the roots of earlier runs: a mutant that ROOT's run did
not reach takes the result an earlier run had for it, but only if that run mutated the same
source, i.e. the mutant's function and the original function read exactly the same in both
``mutants/`` trees (mutmut numbers a function's mutants in order, so a changed function
renumbers them and takes nothing). Tests were only added since, so a kill carried over
stands; a survivor carried over may be killed now. The first root that has it wins; the
table's "from earlier runs" column counts them. ``--missing FILE`` writes the names of the
mutants that still have no result to FILE, one per line: a fresh tree of the current commit
runs them with ``mutmut run $(cat FILE)`` and becomes the next ROOT, with this one among the
``--fill-from`` roots (docs/testing.md). With ``--sample FRACTION`` (and ``--seed N``, default
0) FILE gets a random sample of them instead, that fraction of each module's (at least 5):
when the whole tail costs too long to run, the sample's results estimate its kill rate.
``--sampled FILE`` names such a sample of an earlier summary: its results are then reported
apart, with the kill rate of its non-accepted mutants and a 95 % Wilson interval.
A bad argument, a root without ``mutants/`` or a damaged result file ends in one line
naming it and exit code 1.
"""
import ast
import collections
import json
import math
from pathlib import Path
import random
import re
import sys

TARGET = 90.0
KILLED = {1, 3, 36, 24, -24, 152, 255}          # killed, or the tests hung (mutmut: timeout)
# mutmut's other codes: 0 survived, 33 or 5 no test covers it, 34 skipped, None not run
NAME = re.compile(r'`(sea_adrc_ros\.[^`\s]+__mutmut_\d+)`')


def read_codes(meta: Path) -> dict:
    """Return ``{mutant: exit code or None}`` of one ``.py.meta`` file; ValueError names it."""
    try:
        return json.loads(meta.read_text())['exit_code_by_key']
    except (ValueError, KeyError, TypeError) as error:
        raise ValueError(f'{meta}: not a mutmut result file ({error})') from None


def function_texts(source: Path, module: str) -> dict:
    """Return ``{mutant or orig key: its function's source}`` of one mutated module file."""
    if not source.exists():
        return {}
    text = source.read_text()
    lines = text.splitlines()
    return {f'{module}.{node.name}': '\n'.join(lines[node.lineno - 1:node.end_lineno])
            for node in ast.walk(ast.parse(text))
            if isinstance(node, ast.FunctionDef) and '__mutmut_' in node.name}


def carried_over(module_path: str, missing, current: dict, older_roots) -> dict:
    """Return ``{key: code}`` for ``missing`` keys an earlier run ran on the same source."""
    found = {}
    module = module_path[:-len('.py')].replace('/', '.')
    for older in older_roots:
        meta = older / 'mutants' / (module_path + '.meta')
        if not meta.exists():
            continue
        codes = read_codes(meta)
        texts = function_texts(older / 'mutants' / module_path, module)
        for key in missing:
            if key in found or codes.get(key) is None:
                continue
            orig = key.rsplit('__mutmut_', 1)[0] + '__mutmut_orig'
            if texts.get(key) is not None and texts.get(key) == current.get(key) \
                    and texts.get(orig) == current.get(orig):
                found[key] = codes[key]
    return found


def stratified_sample(names, fraction, seed=0, minimum=5):
    """Return a sorted random sample of ``names``: ``fraction`` of each module's, >= minimum."""
    by_module = collections.defaultdict(list)
    for name in sorted(names):
        by_module[name.split('.')[2]].append(name)
    rng = random.Random(seed)
    sample = []
    for module in sorted(by_module):
        group = by_module[module]
        size = max(minimum, math.ceil(fraction * len(group)))
        sample += rng.sample(group, min(len(group), size))
    return sorted(sample)


def wilson_interval(successes: int, trials: int, z: float = 1.96):
    """Return the Wilson score interval ``(low, high)`` of a binomial proportion (95 %)."""
    if trials == 0:
        return 0.0, 1.0
    p = successes / trials
    centre = (p + z * z / (2 * trials)) / (1 + z * z / trials)
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) \
        / (1 + z * z / trials)
    return max(0.0, centre - half), min(1.0, centre + half)


def main(root='.', docs=None, older=(), missing=None, sample=None, seed=0, sampled=None):
    root = Path(root)
    older_roots = [Path(o) for o in older]
    docs = Path(docs) if docs else root / 'docs' / 'testing.md'
    accepted = set(NAME.findall(docs.read_text())) if docs.exists() else set()
    rows, unexplained, alive_all, without, results = [], [], set(), [], {}
    totals = [0, 0, 0, 0, 0, 0, 0]
    for meta in sorted((root / 'mutants').rglob('*.py.meta')):
        codes = read_codes(meta)
        if not codes:
            continue
        module = str(meta.relative_to(root / 'mutants'))[:-len('.meta')]
        checked = {k: c for k, c in codes.items() if c is not None}   # None: not run
        filled = {}
        if older_roots and len(checked) < len(codes):
            current = function_texts(root / 'mutants' / module,
                                     module[:-len('.py')].replace('/', '.'))
            filled = carried_over(module, [k for k in codes if k not in checked], current,
                                  older_roots)
            checked.update(filled)
        without += [k for k in codes if k not in checked]
        results.update(checked)
        killed = sum(1 for c in checked.values() if c in KILLED)
        timeouts = sum(1 for c in checked.values() if c in KILLED - {1, 3})
        alive = sorted(k for k, c in checked.items() if c not in KILLED)
        alive_all.update(alive)
        equivalent = [k for k in alive if k in accepted]
        unexplained += [(k, checked[k]) for k in alive if k not in accepted]
        scored = len(checked) - len(equivalent)
        row = (len(codes), len(codes) - len(checked), len(filled), killed, timeouts,
               len(equivalent), scored)
        rows.append((module, *row))
        totals = [a + b for a, b in zip(totals, row)]
    print('| module | mutants | not run | from earlier runs | killed (timeouts) '
          '| accepted survivors | other survivors | kill rate of the non-accepted |')
    print('|---|---:|---:|---:|---:|---:|---:|---:|')
    for module, n, not_run, filled, killed, timeouts, equivalent, scored in rows:
        rate = f'{100.0 * killed / scored:.1f} %' if scored else '–'      # '–': none run
        print(f'| `{module}` | {n} | {not_run} | {filled} | {killed} ({timeouts}) '
              f'| {equivalent} | {scored - killed} | {rate} |')
    n, not_run, filled, killed, timeouts, equivalent, scored = totals
    score = 100.0 * killed / max(scored, 1)
    print(f'| **all** | {n} | {not_run} | {filled} | {killed} ({timeouts}) | {equivalent} '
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
    if sampled:
        names = Path(sampled).read_text().split()
        codes = [results[k] for k in names if k in results]
        k = sum(1 for c in codes if c in KILLED)
        a = sum(1 for name in names if results.get(name) is not None
                and results[name] not in KILLED and name in accepted)
        other = len(codes) - k - a
        low, high = wilson_interval(k, k + other)
        print(f'\nsample {sampled}: {len(codes)} of {len(names)} with a result: {k} killed, '
              f'{a} accepted, {other} other survivors; kill rate of the non-accepted '
              f'{100.0 * k / max(k + other, 1):.1f} % (95 % Wilson interval '
              f'{100.0 * low:.1f}-{100.0 * high:.1f} %)')
    if missing:
        chosen = stratified_sample(without, sample, seed) if sample else without
        Path(missing).write_text(''.join(f'{k}\n' for k in chosen))
        what = f'a {sample:g} sample (seed {seed}) of ' if sample else ''
        print(f'\n{len(without)} mutants without a result: {what}their names '
              f'({len(chosen)}) in {missing}')
    return 0 if score >= TARGET else 1


def parse_arguments(arguments):
    """Return ``(positional, options)`` of the command line; ValueError names a bad one."""
    arguments, options = list(arguments), {}
    for flag, convert in (('--missing', str), ('--sample', float), ('--seed', int),
                          ('--sampled', str)):
        if flag in arguments:
            at = arguments.index(flag)
            if at + 1 >= len(arguments):
                raise ValueError(f'{flag} needs a value')
            try:
                options[flag[2:]] = convert(arguments[at + 1])
            except ValueError:
                raise ValueError(f'{flag}: not a {convert.__name__}: '
                                 f'{arguments[at + 1]!r}') from None
            del arguments[at:at + 2]
    if 'sample' in options and not 0.0 < options['sample'] <= 1.0:
        raise ValueError(f'--sample must be in (0, 1], got {options["sample"]:g}')
    fill = arguments.index('--fill-from') if '--fill-from' in arguments else len(arguments)
    positional = arguments[:fill]
    if len(positional) > 2:
        raise ValueError(f'at most ROOT and DOCS before --fill-from, got {positional}')
    for root in positional[:1] + arguments[fill + 1:]:
        if not (Path(root) / 'mutants').is_dir():
            raise ValueError(f'{root}: no mutants/ folder (not the root of a mutmut run)')
    options['older'] = arguments[fill + 1:]
    return positional, options


if __name__ == '__main__':
    try:
        positional, options = parse_arguments(sys.argv[1:] or ['.'])
        sys.exit(main(*positional, **options))
    except (ValueError, OSError) as error:
        print(f'mutation_summary.py: error: {error}', file=sys.stderr)
        sys.exit(1)
