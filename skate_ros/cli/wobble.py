"""``skate-ros wobble``: poles, margins and critical speeds of Rosatello's wobble models."""
from __future__ import annotations

import argparse
import math

from skate_ros.core.wobble.wobble import DEFAULT_CONFIG, RosatelloParams, WobbleAnalyzer, WobbleState
from .jsonout import print_json

HELP = "Poles, margins and critical speeds of Rosatello's speed-wobble Models 1 and 2"
_KMH_PER_MPS = 3.6


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--config', default=None, metavar='F',
                        help=f'parameter file (default: config/{DEFAULT_CONFIG})')
    parser.add_argument('--speed', type=float, default=None, metavar='U',
                        help='speed in m/s (default: u_report from the config)')
    parser.add_argument('--json', action='store_true', help='print one JSON object')


def report(state: WobbleState, config: str) -> dict:
    """The JSON document for one analysed speed (no NaN or infinity in it)."""
    m1, m2 = state.model1, state.model2
    return {
        'config': config,
        'speed_mps': state.speed_mps,
        'model1': {
            'poles': m1.pairs(), 'margin': m1.margin, 'stability': state.model1_stability,
            'least_damped_ratio': m1.least_damped_ratio,
            'least_damped_frequency_hz': m1.least_damped_frequency_hz,
            'critical_speed_mps': state.model1_critical_speed_mps,
            'speed_margin_mps': state.model1_speed_margin_mps,
        },
        'model2': {
            'poles': m2.pairs(), 'margin': m2.margin,
            'least_damped_ratio': m2.least_damped_ratio,
            'least_damped_frequency_hz': m2.least_damped_frequency_hz,
            'critical_speed_mps': state.model2_critical_wobble_speed_mps,
            'speed_margin_mps': state.model2_speed_margin_mps,
            'wobble_pole': (None if state.wobble_pole is None
                            else [state.wobble_pole.real, state.wobble_pole.imag]),
            'wobble_frequency_hz': state.wobble_frequency_hz,
            'self_stable_speed_mps': state.model2_self_stable_speed_mps,
            'below_self_stable_speed': state.below_self_stable_speed,
            'divergence_rate_per_s': state.divergence_rate_per_s,
        },
    }


def _fmt_speed(u: float | None) -> str:
    return 'none in range' if u is None else f'{u:.3f} m/s ({u * _KMH_PER_MPS:.1f} km/h)'


def _fmt_poles(pairs: list[list[float]]) -> str:
    return ', '.join(f'{re:+.4g}{im:+.4g}j' for re, im in pairs)


def run(args: argparse.Namespace) -> int:
    params = RosatelloParams.from_config(args.config)
    speed = params.u_report if args.speed is None else args.speed
    state = WobbleAnalyzer(params).at_speed(speed)
    doc = report(state, str(args.config or DEFAULT_CONFIG))
    if args.json:
        print_json(doc, indent=None)
        return 0
    u = state.speed_mps
    print(f'Rosatello speed wobble at u = {u:.3f} m/s ({u * _KMH_PER_MPS:.1f} km/h), '
          f'config {doc["config"]}')
    print(f'{"model":<8}{"critical speed":<28}{"margin 1/s":>12}{"min zeta":>10}  state')
    for name in ('model1', 'model2'):
        part = doc[name]
        state_word = part.get('stability') or ('stable' if part['margin'] < 0 else 'unstable')
        print(f'{name:<8}{_fmt_speed(part["critical_speed_mps"]):<28}{part["margin"]:>12.4g}'
              f'{part["least_damped_ratio"]:>10.3f}  {state_word}')
    for name in ('model1', 'model2'):
        print(f'{name} poles: {_fmt_poles(doc[name]["poles"])}')
    freq = doc['model2']['wobble_frequency_hz']
    if freq is not None and math.isfinite(freq):
        real = doc['model2']['wobble_pole'][0]
        print(f'model2 wobble mode: {freq:.2f} Hz, real part {real:+.4g} 1/s')
    else:
        print('model2 wobble mode: none at this speed (no tracked oscillatory pole in the '
              f'{params.wobble_f_min_hz:g}-{params.wobble_f_max_hz:g} Hz band)')
    if state.below_self_stable_speed:
        print(f'model2 below its self-stable speed '
              f'({state.model2_self_stable_speed_mps:.3f} m/s): real pole '
              f'{state.divergence_rate_per_s:+.4g} 1/s, balanced by the rider, not a wobble')
    return 0
