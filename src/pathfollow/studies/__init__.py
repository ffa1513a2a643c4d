"""The multi-run studies of ``pathfollow paper`` and ``pathfollow study``, one module each.

- :mod:`~pathfollow.studies.knot_spikes`: the knot-spike study (control jumps at the knots
  against the desired offset and the sample time; ``pathfollow study knot-spikes``).
- :mod:`~pathfollow.studies.robustness`: the robustness study (paper-k4 under payloads,
  mass errors, noise and delay; ``pathfollow study robustness``) runs its cases
  (:mod:`~pathfollow.studies.robustness_cases`) and writes their table and reading
  (:mod:`~pathfollow.studies.robustness_table`).
- :mod:`~pathfollow.studies.torques`: paper-k4 against redundancy resolution, a soft start
  and actuator limits (``pathfollow study torques``).
- :mod:`~pathfollow.studies.speed_profile`: the speed profile against the reactive
  governor alone and against no limits (``pathfollow study speed-profile``).
- :mod:`~pathfollow.studies.paper`: the paper's whole study (``pathfollow paper``); it
  writes report.md with :mod:`~pathfollow.studies.paper_report`, whose *Checks* table
  :mod:`~pathfollow.studies.paper_checks` computes, into the folders
  :mod:`~pathfollow.studies.paper_layout` names.

Nothing is imported here: each study pulls in JAX and the simulation when it is imported.
"""
