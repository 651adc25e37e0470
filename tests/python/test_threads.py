"""A model is const: several Python threads may call it at once, and each call releases the GIL while it computes."""
import sys
import threading

import numpy as np

import freemo
from conftest import SPEECH


def test_concurrent_calls_give_the_serial_results(model, speech):
    history = np.random.default_rng(3).normal(size=(25, 4, 108)).astype(np.float32)
    mfcc = freemo.features(speech)[:400].reshape(4, 100, 13).transpose(0, 2, 1).copy()
    jobs = [("generate", s) for s in range(4)] + [("forward", s) for s in range(4)]

    def run(job):
        kind, seed = job
        if kind == "generate":
            return model.generate(speech, samples=2, seed=seed)
        return model.forward_chunk(history, mfcc, mode="trans" if seed % 2 else "zero", seed=seed)

    serial = [run(j) for j in jobs]
    results = [None] * len(jobs)
    barrier = threading.Barrier(len(jobs))

    def worker(i):
        barrier.wait()
        for _ in range(3):
            r = run(jobs[i])
            assert results[i] is None or np.array_equal(results[i], r)
            results[i] = r

    threads = [threading.Thread(target=worker, args=(i,)) for i in range(len(jobs))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for want, got in zip(serial, results):
        np.testing.assert_array_equal(got, want)


def test_the_gil_is_released_during_compute(model, speech):
    """While one thread generates, Python code runs in another. With a switch interval of 100 s the interpreter never
    takes the GIL from a thread by time, so the main thread runs only while the worker has released it: a call that
    held the GIL through its compute would leave the main thread nothing until the worker is done."""
    started, done = threading.Event(), threading.Event()

    def generate():
        started.set()
        model.generate(speech, samples=8, seed=1)
        done.set()

    old = sys.getswitchinterval()
    sys.setswitchinterval(100)
    try:
        t = threading.Thread(target=generate)
        t.start()
        started.wait()
        spins = 0
        while not done.is_set() and spins < 100000:
            spins += 1
        overlapped = not done.is_set()
    finally:
        sys.setswitchinterval(old)
    t.join()
    assert overlapped and spins == 100000, f"the main thread ran {spins} loop iterations, then the model was done"


def test_features_and_switch_codes_from_threads(speech):
    want_f, want_c = freemo.features(speech), freemo.switch_codes(SPEECH)
    out = []

    def worker():
        out.append((freemo.features(speech), freemo.switch_codes(SPEECH)))

    threads = [threading.Thread(target=worker) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(out) == 4
    for f, c in out:
        np.testing.assert_array_equal(f, want_f)
        np.testing.assert_array_equal(c, want_c)
