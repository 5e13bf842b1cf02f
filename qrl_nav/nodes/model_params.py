# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""The model options as node parameters, for agent_node and trainer_node alike.

A new run's defaults (TrainConfig's): trainer_node builds its learner from them, and
agent_node a bare model name, so the two build the same network. sim_node does not
import this module (it knows no learning).
"""

from qrl_nav.learner.config import TrainConfig
from qrl_nav.models.circuit import ENCODING_CHOICES, LAYER0_CHOICES
from qrl_nav.models.heads import ACTOR_OUTPUTS
from qrl_nav.models.zoo import FEATURE_SCALINGS
from qrl_nav.nodes.common import Param

_NEW_RUN = TrainConfig()
MODEL_OPTION_PARAMETERS = {
    'feature_scaling': Param(_NEW_RUN.feature_scaling,
                             "circuit input: 'raw' features or rescaled to [-pi, pi]",
                             choices=FEATURE_SCALINGS),
    'circuit_actor_output': Param(_NEW_RUN.circuit_actor_output,
                                  "circuit actor: 'linear' w<Z> (paper) or 'tanh' tanh(w<Z>)",
                                  choices=ACTOR_OUTPUTS),
    'circuit_layer0': Param(_NEW_RUN.circuit_layer0,
                            "circuit layer 0: 'entangled' RX RY RZ + CZ ring (paper) or "
                            "'rotations'", choices=LAYER0_CHOICES),
    'circuit_encoding': Param(_NEW_RUN.circuit_encoding,
                              "encoding axis by position: 'xyz' X, Y, Z, X, ..., or one axis",
                              choices=ENCODING_CHOICES),
}
