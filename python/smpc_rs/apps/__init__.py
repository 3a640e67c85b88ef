"""The applications built on the library: the ``smpc-rs`` command line (``cli``) and its
sweep-file format (``config``), the paper's Example 1 (``example``, ``example_figures``),
the baseline comparison (``compare``), scenario S2 with its actuator limits
(``constrained``) and the measured stability map (``stability_map``).

``import smpc_rs`` does not import them; nothing in the library imports them.
"""
