"""Design sweeps (docs/sweeps.md): a spec's ``[sweep]`` table expanded into points
(:mod:`.points`), each designed as a pure task (:mod:`.point`) on an engine (:mod:`.engines`:
this process, local processes, Dask), written as one table, a Pareto plot and a page
(:mod:`.output`)."""
