"""Loggers that sample on their own period only.

Drake's `LogVectorOutput` logs on forced publishes too, so a simulator set to publish at every
step (`SimulatorConfig.publish_every_time_step`) would log twice at some times; the labs take
finite differences of their logs, and a repeated time would divide by zero.
"""

from pydrake.systems.framework import DiagramBuilder, OutputPort, TriggerType
from pydrake.systems.primitives import LogVectorOutput, VectorLogSink


def LogPeriodically(port: OutputPort, builder: DiagramBuilder, period: float) -> VectorLogSink:
    """A VectorLogSink of `port` sampled every `period` seconds from t = 0, and at no other time.

    Args:
        port: the output port to log.
        builder: the diagram builder the port's system is in.
        period: the sampling period (s), positive.
    """
    return LogVectorOutput(port, builder, {TriggerType.kPeriodic}, period)
