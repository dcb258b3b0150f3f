"""The logic of the studies under results/, with public names; mjx_mips.commands.<name> (run by
sweeps/<name>.py) reads their inputs and writes their pages.

    learning_curves  tabulate's tables and plots: reward at fixed iterations, success, iterations to a threshold
    switch_timing    when does kept exploration pay? re-success after the switch, gains against the reference
    blend_step       how far mi_em_blend's first update after the switch moves its mean
    knob_choice      the tuning rule: best mean, ties by overlapping CIs, the incumbent kept when tied
    k_comparison     does the batch size change who wins? rankings of two roots side by side
    mi_estimator     the equal-frequency MI estimator against known answers (bias, spread, separation)
    figure1          the paper's Fig. 1 on synthetic: one-shot fits and the sampling loop
    benchmarks       the rollout engine and one iteration measured, and the report of the records
    mi_study         the MI-weighting study's configurations as sweeps/run.py command lines
    mi_weighting     does MI weighting pay? the late-switch re-success against the fixed-task cost
    relevance_map    e_t of an MI method over the iterations
    replay_bound     the bound on MJX's float32 drift from MuJoCo C
"""
