"""The options of every simulation: integration, the true arm's friction, the delay, sampling."""

from __future__ import annotations

from acm_design.options.declaration import Option, Range

#: the integration of every simulation (SimSettings' defaults are these)
RUN_OPTIONS = (
    Option(
        "step",
        "--step",
        "float",
        "RK4 step h [s] (default %(default)s)",
        "",
        "s",
        default=0.0005,
        valid=Range(1e-6, 0.01, unit="s", why="RK4 step h", where="`--step`"),
    ),
    Option(
        "horizon",
        "--horizon",
        "float",
        "final time [s] (default %(default)s)",
        "Section 4",
        "s",
        default=2.0,
        valid=Range(0, 1e4, low_open=True, unit="s", why="final time", where="`--horizon`"),
    ),
)
#: the true arm's joint friction (never the controllers' nominal model's)
FRICTION_OPTIONS = (
    Option(
        "friction",
        "--friction",
        "text",
        "joint friction of the true arm: none (the paper's (3.1); default), viscous, "
        "coulomb, full (roboticstoolbox's Puma560 values)",
        default="none",
    ),
    Option(
        "friction_vs",
        "--friction-vs",
        "float",
        "v_s [rad/s] of the Coulomb term's smooth sign tanh(qdot/v_s) (default: the model file's)",
        unit="rad/s",
        valid=Range(
            0,
            10,
            low_open=True,
            unit="rad/s",
            why="velocity scale v_s of the true arm's smooth Coulomb sign tanh(qdot / v_s)",
            where="`--friction-vs`, `friction.v_s` (model file)",
        ),
    ),
)
#: how a sampled-data controller's states advance over a period (simulate, table,
#: rate-sweep, export-c)
DISCRETIZATION = Option(
    "discretization",
    "--discretization",
    "choice",
    "how a sampled-data controller's states advance over a period (default %(default)s)",
    choices=("euler", "rk4"),
    default="euler",
)
#: how the delay of the delay environments acts
DELAY_OPTIONS = (
    Option(
        "delay_mode",
        "--delay-mode",
        "text",
        "how the delay acts (delay environments only): model (N_o, D_o late; default), "
        "loop (torque late), sampled (controller every T, zero-order hold), none",
    ),
    Option(
        "delay",
        "--delay",
        "float",
        "computational delay T [s] (default: the file's)",
        "Section 4",
        "s",
        valid=Range(
            0,
            1,
            low_open=True,
            unit="s",
            why="computational delay T (Section 4: 0.05 s)",
            where="`--delay`, `delay.seconds`",
        ),
    ),
)
#: a sampled-data run of simulate and table
SAMPLING_OPTIONS = (
    Option(
        "sample_rate",
        "--sample-rate",
        "float",
        "run the controller sampled-data at this rate [Hz] (zero-order hold; what the "
        "exported C does); its period must be a whole number of steps",
        unit="Hz",
        valid=Range(
            0,
            1e6,
            low_open=True,
            unit="Hz",
            why="controller sampling rate; its period must be a whole number of steps h",
            where="`--sample-rate`",
        ),
    ),
    DISCRETIZATION,
)

#: actuators and sensors of a sampled-data run (acm_design/simulation/realism.py), off by
#: default; they need --sample-rate
REALISM_OPTIONS = (
    Option(
        "torque_limit",
        "--torque-limit",
        "text",
        "saturate the applied torque: 'effort' (the arm's URDF effort limits) or N m, one "
        "value or one per joint (comma-separated)",
        unit="N m",
    ),
    Option(
        "torque_rate",
        "--torque-rate",
        "text",
        "limit the applied torque's rate of change [N m/s], one value or one per joint",
        unit="N m/s",
    ),
    Option(
        "anti_windup",
        "--anti-windup",
        "choice",
        "while a torque limit binds: 'hold' the controller's states (conditional "
        "integration of x_f and theta_hat) or 'none'",
        choices=("hold", "none"),
        default="hold",
    ),
    Option(
        "encoder_counts",
        "--encoder-counts",
        "int",
        "quantise the sampled q to encoder counts per motor revolution (through each "
        "joint's gear ratio G: one count is 2 pi / (counts |G|) rad)",
        valid=Range(
            1,
            2**31,
            integer=True,
            why="encoder counts per motor revolution",
            where="`--encoder-counts`",
        ),
    ),
    Option(
        "encoder_side",
        "--encoder-side",
        "choice",
        "where the encoder counts: on the 'motor' (its counts through each joint's gear ratio) "
        "or on the 'joint' (counts per joint revolution)",
        choices=("motor", "joint"),
        default="motor",
    ),
    Option(
        "q_noise",
        "--q-noise",
        "float",
        "Gaussian noise on the sampled q: its standard deviation [rad]",
        unit="rad",
        valid=Range(0, 1, unit="rad", why="noise on the sampled q", where="`--q-noise`"),
    ),
    Option(
        "qdot_noise",
        "--qdot-noise",
        "float",
        "Gaussian noise on the sampled qdot: its standard deviation [rad/s]",
        unit="rad/s",
        valid=Range(0, 100, unit="rad/s", why="noise on the sampled qdot", where="`--qdot-noise`"),
    ),
    Option(
        "velocity_cutoff",
        "--velocity-cutoff",
        "float",
        "estimate qdot from the sampled q (backward difference through a first-order "
        "low-pass of this cutoff [Hz]) instead of reading it",
        unit="Hz",
        valid=Range(
            0,
            1e5,
            low_open=True,
            unit="Hz",
            why="cutoff of the velocity estimate's filter",
            where="`--velocity-cutoff`",
        ),
    ),
    Option(
        "drop_probability",
        "--drop-probability",
        "float",
        "probability that a sample is dropped (the torque and the controller's states are "
        "held one more period)",
        valid=Range(0, 0.99, why="probability of a dropped sample", where="`--drop-probability`"),
    ),
    Option(
        "jitter",
        "--jitter",
        "float",
        "sample-time jitter as a fraction of the period T: each sample is taken late by a "
        "uniform draw in [0, jitter T] (at most one step h); the controller keeps its nominal "
        "clock",
        valid=Range(0, 0.99, why="sample-time jitter (fraction of T)", where="`--jitter`"),
    ),
    Option(
        "realism_seed",
        "--realism-seed",
        "int",
        "seed of the noise, the dropped samples and the jitter (default %(default)s)",
        default=0,
        valid=Range(
            0,
            2**63 - 1,
            integer=True,
            why="seed of the sensor noise, the drops and the jitter",
            where="`--realism-seed`",
        ),
    ),
)
