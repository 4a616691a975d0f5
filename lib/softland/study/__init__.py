"""The case study of Sec. 4: a transportation vehicle stopping on a track.

Built on the core :mod:`softland` and never imported by it:

- :mod:`~softland.study.case_study`: every value (unit, equation, reason) and every reading
  of the paper's text (the ledger);
- :mod:`~softland.study.vehicle`: the vehicle + actuator model (1)+(14), its ZOH and the
  polytopic cover (6);
- :mod:`~softland.study.design`: the offline design as one :class:`Design`, cached in
  ``figures/data/design.json`` by a hash of its inputs;
- :mod:`~softland.study.closed_loop`, :mod:`~softland.study.trials`,
  :mod:`~softland.study.summary`, :mod:`~softland.study.montecarlo`: trials on sampled
  true plants, the one paired-trial runner, the run summary every data file records, the
  Monte Carlo;
- :mod:`~softland.study.worst_case`, :mod:`~softland.study.search_bench`: the falsifier on
  both rules (the worst case of Fig. 2's claims), and the search against uniform sampling
  and psy-taliro;
- :mod:`~softland.study.baselines`, :mod:`~softland.study.atlas`,
  :mod:`~softland.study.cases`: four controllers side by side, the claim atlas on dask,
  the atlas's case studies;
- :mod:`~softland.study.claims`: the verdict rules for the paper's claims;
- :mod:`~softland.study.figures`, :mod:`~softland.study.recording`,
  :mod:`~softland.study.report`, :mod:`~softland.study.benchmark`: Fig. 1-3, the rerun
  recording, the report, the timings;
- :mod:`~softland.study.paths`, :mod:`~softland.study.cache`: where files live; the
  input-hash cache of expensive calls.

One command line (:mod:`softland.study.cli`): ``python -m softland.study
{design,pipeline,report,bench,search-bench,baselines,cases,atlas,viewer}``. Needs the ``study``
extra (matplotlib, rerun-sdk).
"""
