"""The world broker as a library: ground truth, simulated time and every delivery decision.

``Broker`` (runtime.broker.broker) runs a mission for the agent nodes that join over a
Zenoh session; the command that serves it and writes the run folder is
``launch.py broker`` (cli.broker -> experiments.served_mission.serve_networked_mission).
"""

from runtime.broker.broker import CLOCKS, DEFAULT_DEADLINE_S, FIRST_DEADLINE_S, Broker, BrokerError
from runtime.broker.delivery import warm_up
from runtime.broker.records import OUTCOME_COLUMNS, STAT_NAMES, TrialRecord, id_ranges, save_records

__all__ = ["CLOCKS", "DEFAULT_DEADLINE_S", "FIRST_DEADLINE_S", "OUTCOME_COLUMNS", "STAT_NAMES", "Broker",
           "BrokerError", "TrialRecord", "id_ranges", "save_records", "warm_up"]
