"""The paper's measurements on snapshots and time series (pure numpy; no Warp).

Ikeda, Wada & Hayakawa, EPL 99, 68005 (2012).  Functions for one-shot use, small compute objects
with ``accumulate(...)`` for time averages, results as numpy arrays, ``plot(ax=None)`` helpers.
"""

from .fields import VelocityField, cell_sums, velocity_field
from .order import (OrderParameter, order_parameter, order_parameter_series, random_mixture_order_parameter,
                    strip_composition, time_average)
from .profiles import Profiles, profiles, temperature_profile
from .correlation import VelocityCorrelation, first_zero_crossing, velocity_correlation
from .energy import EnergyBalance, energy_balance, energy_rates, pair_potential_energy
from .phases import (FLOWING_PHASES, PHASES, PhaseFeatures, classify_features, classify_phase, drift_velocity, flow_stop_time,
                     particle_current, phase_features, species_mean_velocity,
                     steady_state_start)
from .recorder import Recorder
from .gas import (GAS_COHERENCE_MAX, GAS_DEMIXING_MAX, SpeciesDemixing, TransverseCoherence, coherence_phase,
                  demixing_phase, species_demixing, transverse_coherence)
from .spectrum import VelocitySpectrum, velocity_spectrum
from .balance import ENERGY_FIELDS, energy_balance_from_means, point_energy_balance, stored_energy_balance

__all__ = ["VelocityField", "velocity_field", "cell_sums",
           "order_parameter", "strip_composition", "random_mixture_order_parameter", "OrderParameter",
           "order_parameter_series", "time_average",
           "Profiles", "profiles", "temperature_profile", "VelocityCorrelation", "velocity_correlation",
           "first_zero_crossing",
           "EnergyBalance", "energy_balance", "energy_rates", "pair_potential_energy",
           "PHASES", "FLOWING_PHASES", "PhaseFeatures", "phase_features", "classify_features", "classify_phase",
           "flow_stop_time", "steady_state_start", "drift_velocity", "particle_current", "species_mean_velocity", "Recorder",
           "TransverseCoherence", "transverse_coherence", "coherence_phase", "GAS_COHERENCE_MAX",
           "SpeciesDemixing", "species_demixing", "demixing_phase", "GAS_DEMIXING_MAX",
           "VelocitySpectrum", "velocity_spectrum",
           "point_energy_balance", "energy_balance_from_means", "stored_energy_balance", "ENERGY_FIELDS"]
