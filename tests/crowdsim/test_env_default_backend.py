"""The no-argument environment (the MPC + LIP stack) passes PettingZoo's checkers."""

from pettingzoo.test import parallel_api_test, parallel_seed_test

import crowdsim


def test_default_env_passes_api_and_seed_tests():
    parallel_api_test(crowdsim.parallel_env(max_steps=12), num_cycles=12)
    parallel_seed_test(lambda: crowdsim.parallel_env(max_steps=12), num_cycles=12)
