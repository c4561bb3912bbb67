# skate-ros archive: a folder of sessions through analyze / fit / warn-eval on Dask, one table.
/**:
  ros__parameters:
    # LocalCluster workers when --workers is not given; 0 = one per core (os.cpu_count()).
    workers: 0
    # One thread per worker: the jobs are numpy/scipy loops that hold the GIL most of the time.
    threads_per_worker: 1
    # Dask dashboard of the LocalCluster: ':0' = a free port (8787, Dask's default, is often taken
    # on shared machines). Printed when bokeh is installed; '' = no dashboard.
    dashboard_address: ':0'
    # Jobs run when --jobs is not given (comma-separated, from analyze, fit, warn-eval).
    jobs: 'analyze,fit'
    # The per-session part files are merged into results.parquet / results.csv at least this
    # often during a run (and always at its end), s.
    compact_interval_s: 60.0
    # Leftover temporary files of a killed writer are removed after this age, s.
    stale_tmp_s: 3600.0
    # Parameter files of the jobs (ros__parameters YAML, as the subcommands' --config).
    analysis_config: 'analysis.yaml'
    estimator_config: 'estimator.yaml'
    # Seconds between progress lines when stderr is not a terminal.
    progress_interval_s: 10.0
    # How long to wait for a --scheduler to answer, and then for its first worker, s.
    connect_timeout_s: 30.0
    # --report DIR: forest plots (one row per session) and the Markdown page.
    report:
      figure_width_in: 7.0
      row_height_in: 0.3        # per session in a forest plot
      min_height_in: 2.5
      dpi: 110
