"""The run parameters on a real rclpy node: declared with descriptors, read-only once declared."""

from __future__ import annotations

import pytest


def test_run_parameters_are_described_and_read_only() -> None:
    import rclpy
    from rclpy.parameter import Parameter

    from rsw_bringup.launcher import domain_lease
    from rsw_graph import params

    with domain_lease() as dom:
        ctx = rclpy.Context()
        rclpy.init(context=ctx, domain_id=dom)
        try:
            node = rclpy.create_node("rsw_params_test", context=ctx, parameter_overrides=[
                Parameter("scenario_file", value="/tmp/s.yaml"), Parameter("run_index", value=4),
                Parameter("period_ms", value=2.5)])
            p = params.declare(node)
            assert p == params.RunParams(scenario_file="/tmp/s.yaml", run_index=4, period_ms=2.5)
            desc = node.describe_parameter("run_index")
            assert desc.read_only and "simulator run" in desc.description
            assert desc.integer_range[0].from_value == 0
            for name, value in (("run_index", 9), ("mode", "realtime"), ("scenario_file", "/etc/passwd")):
                res = node.set_parameters([Parameter(name, value=value)])[0]
                assert not res.successful, name
            assert node.get_parameter("run_index").value == 4
            node.destroy_node()
        finally:
            rclpy.shutdown(context=ctx)


@pytest.mark.parametrize("bad", [-1])
def test_out_of_range_run_index_is_refused(bad: int) -> None:
    import rclpy
    from rclpy.exceptions import InvalidParameterValueException
    from rclpy.parameter import Parameter

    from rsw_bringup.launcher import domain_lease
    from rsw_graph import params

    with domain_lease() as dom:
        ctx = rclpy.Context()
        rclpy.init(context=ctx, domain_id=dom)
        try:
            node = rclpy.create_node("rsw_params_test2", context=ctx, parameter_overrides=[
                Parameter("scenario_file", value="/tmp/s.yaml"), Parameter("run_index", value=bad)])
            with pytest.raises(InvalidParameterValueException):
                params.declare(node)
            node.destroy_node()
        finally:
            rclpy.shutdown(context=ctx)
