# Estimator node (the estimator itself is configured in estimator.yaml, section `online`).
estimator:
  ros__parameters:
    estimator_config: estimator.yaml
    force_sync_timeout_s: 0.003   # wait this long for the F_N sample of a marker frame
    force_absent_after_s: 1.0     # no F_N for this long: stop waiting, F_N is estimated
    sync_check_period_s: 0.002    # how often a waiting frame is looked at
    diagnostics_period_s: 1.0
