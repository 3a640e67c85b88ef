"""Inputs that once killed the interpreter (a stack overflow, threads without end) run
in a child process here, so that a regression fails the test instead of pytest."""

from child import run_child


def test_a_million_term_expression_compiles_and_evaluates():
    # A recursive compiler overflowed the stack (SIGSEGV) on this; a quadratic one took
    # seconds at 3e4 terms. Values against the plain sum; time bounded generously.
    out = run_child(
        """
        import time
        import smpc_rs as sr
        n = 10**6
        start = time.perf_counter()
        ones = sr.models.Expression(1, 0, f="+".join(["1"] * n), g="1")
        states = sr.models.Expression(1, 0, f="+".join(["x1"] * n), g="1")
        mixed = sr.models.Expression(1, 0, f="+".join(["k*x1^2"] * n), g="1", params={"k": 3.0})
        print(time.perf_counter() - start)
        print(ones.drift_gain([0.5])[0], states.drift_gain([0.5])[0], mixed.drift_gain([0.5])[0])
        """
    )
    seconds, values = out.splitlines()
    assert float(seconds) < 30.0
    assert [float(v) for v in values.split()] == [1e6, 5e5, 7.5e5]


def test_a_callable_running_monte_carlo_on_its_own_plant_raises_recursion_error():
    # Each nested monte_carlo runs on new threads, where Python's recursion limit starts
    # afresh: without a nesting limit this made thousands of threads and never ended.
    out = run_child(
        """
        import smpc_rs as sr
        ctrl = sr.SMPC(lam=[-0.5])
        levels, most_threads = [0], [0]

        def threads():
            with open("/proc/self/status") as status:
                return next(int(line.split()[1]) for line in status if line.startswith("Threads:"))

        def f(x, eta, p):
            levels[0] += 1
            most_threads[0] = max(most_threads[0], threads())
            sr.monte_carlo(plant, ctrl, 5, 1, x0=[0.0, 0.0])
            return x[1]

        plant = sr.models.PythonPlant(2, 0, f=f, g=lambda x, e, p: 1.0)
        for run in (
            lambda: sr.monte_carlo(plant, ctrl, 5, 1, x0=[0.0, 0.0]),
            lambda: sr.simulate(plant, ctrl, 5, x0=[0.0, 0.0]),
        ):
            levels[0] = 0
            try:
                run()
                print("no error")
            except RecursionError as exc:
                print(levels[0], most_threads[0], exc)
        """
    )
    lines = out.splitlines()
    assert len(lines) == 2, out
    for line in lines:
        levels, most_threads, message = line.split(" ", 2)
        # the top-level call and 32 nested ones called f; the 34th call raised
        assert int(levels) == 33
        assert int(most_threads) < 100  # two per level (the study and its pool), not thousands
        assert message.startswith("PythonPlant calls nest more than 32 deep")
