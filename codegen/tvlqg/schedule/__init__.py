"""Sensor-activation scheduling (seed 001, Boel & van Schuppen, sections II-IV).

- :mod:`.spec`: the ``[schedule]`` spec kind -> :class:`.problem.ScheduleProblem`;
- :mod:`.riccati`: filter Riccati recursion (eq. 25), Kalman gain (eq. 27), Qc Riccati (eq. 73);
- :mod:`.costs`: the section III cost of a schedule; :mod:`.separation`: section IV;
- :mod:`.search`: exact / epsilon-optimal branch and bound, :mod:`.bounds` its lower bound,
  :mod:`.dominance` its convex-combination pruning, :mod:`.brute_force` the independent check,
  :mod:`.heuristics` greedy, periodic and rollout baselines;
- :mod:`.threshold`: the scalar threshold structure of section III.D.
"""
