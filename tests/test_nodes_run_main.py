"""The one ``run_main``: exit codes for a clean stop, a shutdown race and a real error."""
import rclpy
from rclpy.node import Node
from sea_adrc_ros.nodes.process import run_main


def _node():
    return Node('run_main_probe')


def test_a_finished_node_exits_with_zero():
    def body(node, executor):
        node.finished = True
    assert run_main(_node, args=[], body=body, sigterm=False) == 0


def test_an_error_after_shutdown_is_a_clean_stop():
    """SIGINT shuts the context down; a call that then fails is not the node's error."""
    def body(node, executor):
        rclpy.shutdown()                       # what rclpy's signal handler does
        raise RuntimeError('failed to initialize wait set: the given context is not valid')
    assert run_main(_node, args=[], body=body, sigterm=False) == 0


def test_a_real_error_is_one_line_and_exit_code_one(capfd):
    def body(node, executor):
        raise ValueError('bag not found: x.mcap')
    assert run_main(_node, args=[], body=body, sigterm=False) == 1
    err = capfd.readouterr().err
    assert err.strip() == 'run_main_probe: error: bag not found: x.mcap'
