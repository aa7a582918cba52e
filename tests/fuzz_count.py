"""Count the defects tests/test_fuzz_api.py finds, per class, without asserting (issue 9).

Run from the repository root against the code on PYTHONPATH (not collected by pytest)::

    FLEXSLEW_FUZZ_EXAMPLES=400 PYTHONPATH=src python tests/fuzz_count.py

Every call the fuzz tests make is classified (traceback, silent-accept, non-physical,
message-unnamed) and counted; a distinct defect is a (class, target, argument or exception
type). A call that does not answer within 5 s (20 s for a simulation) counts as a traceback.
The draws are deterministic (derandomized hypothesis), so the same command on two versions of
the code compares like with like.
"""
import collections, os, signal, sys, time
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import test_fuzz_api as F

class Hang(Exception):
    pass

def _alarm(*a):
    raise Hang("no answer within 5 s")

signal.signal(signal.SIGALRM, _alarm)
rec = collections.Counter(); sigs = collections.defaultdict(set); draws = collections.Counter()
examples = collections.defaultdict(list)
cur = [None]

def recorder(call, spec, args, check, names=None):
    signal.alarm(5)
    try:
        cls, detail = F.classify(call, spec, args, check, names)
    finally:
        signal.alarm(0)
    draws[cur[0]] += 1
    if cls:
        bad, _ = F.validity(spec, args)
        key = (cls, cur[0], tuple(bad) if cls == F.SILENT else detail.split(":")[0][:40])
        rec[cls] += 1; sigs[cls].add(key)
        if len(examples[key]) < 1: examples[key].append((args, detail))

F.assert_ok = recorder
orig_e2e = F.e2e_outcome
def e2e(args):
    signal.alarm(20)
    try:
        cls, detail = orig_e2e(args)
    except Hang:
        cls, detail = F.TRACEBACK, "Hang"
    finally:
        signal.alarm(0)
    draws["e2e"] += 1
    if cls:
        key = (cls, "e2e", detail[:40]); rec[cls] += 1; sigs[cls].add(key)
        if not examples[key]: examples[key].append((args, detail))
    return None, ""
F.e2e_outcome = e2e
t0 = time.time()
for name in sorted(dir(F)):
    if name.startswith("test_fuzz_"):
        cur[0] = name[10:]
        try:
            getattr(F, name)()
        except Exception as e:
            print("test crashed", name, type(e).__name__, str(e)[:200])
print(f"draws {sum(draws.values())} in {time.time()-t0:.1f} s:", dict(draws))
for cls in (F.TRACEBACK, F.SILENT, F.NONPHYSICAL, F.UNNAMED):
    print(f"{cls}: {rec[cls]} failing calls, {len(sigs[cls])} distinct (target, argument/kind)")
for k in sorted(examples, key=str):
    a, d = examples[k][0]
    print("  ", k, "|", repr(a)[:150], "|", d[:150])
