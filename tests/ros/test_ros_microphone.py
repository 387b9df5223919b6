"""The virtual microphone as a ROS stream (issue: pressure published as a ROS stream, in Pa):
the simulator with ``microphone:=true`` publishes microphone/pressure, pressure_rail and
pressure_wheel, gap-free at the stage rate, bit for bit a direct rollnoise_core run (near and
far rail), the microphone's fixed frame on /tf_static; a pad change at run time is refused."""

from __future__ import annotations

import signal

import numpy as np
import pytest
import ros_helpers as H

FS = 12800.0  # the stage then runs at the engine's rate
N_CHUNKS = 14  # 1.12 s: the wheel passes the microphone (x = 20 m, at 0.63 s) and leaves its 10 m window
X_MIC, WINDOW = 20.0, 10.0


def test_microphone_stream_equals_the_core(tmp_path, procs):
    from rollnoise_core.passby import Geometry
    from rollnoise_ros import topics as T
    from rollnoise_ros.convert import msg_to_arrays

    expected, first, x0 = H.direct_microphone("stiff-300", N_CHUNKS, X_MIC, WINDOW, seed=5, fs=FS)
    topics = [T.absolute(c.topic) for c in T.MICROPHONE_CHANNELS] + ["/tf", "/tf_static"]
    bag = tmp_path / "mic"
    rec = procs.start(H.node_cmd("record", output=str(bag), topics=topics, discover_period=0.2), "record")
    rec.wait_for("recording to", 30)
    sim = procs.start(
        H.node_cmd(
            "simulator",
            case="stiff-300",
            seed=5,
            fs_hz=FS,
            pacing="max",
            duration_s=N_CHUNKS * 1024 / FS,
            microphone=True,
            microphone_x_m=X_MIC,
            microphone_window_m=WINDOW,
            wait_for_subscriptions=len(T.MICROPHONE_CHANNELS),  # the recorder's (not the wheelset topics)
            wait_for_tf_subscribers=1,  # and its /tf and /tf_static, discovered after (none came: flaky)
        ),
        "simulator",
    )
    assert sim.wait(300) == 0, sim.output()
    rec.signal(signal.SIGINT)
    assert rec.wait(30) == 0, rec.output()
    msgs = H.bag_chunks(bag)
    for spec in T.MICROPHONE_CHANNELS:
        arrs = [msg_to_arrays(m) for m in msgs[T.absolute(spec.topic)]]
        assert arrs[0].first_sample_index == first and arrs[0].fs_hz == FS  # the stage rate
        assert arrs[0].units == ("Pa",) and msgs[T.absolute(spec.topic)][0].header.frame_id == "microphone"
        idx = [a.first_sample_index for a in arrs]
        ends = [a.first_sample_index + a.data.shape[1] for a in arrs]
        assert idx[1:] == ends[:-1]  # gap-free
        got = np.concatenate([a.data[0] for a in arrs])
        assert H.same_bits(got, expected[spec.core_name]), spec.name
    p = expected["pressure"]
    assert np.sqrt(np.mean(p**2)) > 2e-3  # the passage is heard: > 40 dB
    assert H.same_bits(p, expected["pressure_rail"] + expected["pressure_wheel"])
    (static,) = msgs["/tf_static"]
    (t,) = [t for t in static.transforms if t.child_frame_id == "microphone"]
    assert (t.transform.translation.x, t.transform.translation.z) == (X_MIC, 1.2)
    half = 0.5 * Geometry().rail_spacing_m  # the rails' centre lines, 1.507 m apart
    assert t.transform.translation.y == pytest.approx(-(7.5 - half))  # beside the simulated rail
    assert x0 < X_MIC - WINDOW  # the start-up ramp ends before the window


@pytest.mark.realtime
def test_microphone_refuses_a_pad_change(procs):
    """The microphone's rail table is built for the track: a pad change is rejected with its
    reason; a speed change is accepted; the stream goes on."""
    from rcl_interfaces.msg import Parameter as ParameterMsg
    from rcl_interfaces.msg import ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters

    sim = procs.start(
        H.node_cmd(
            "simulator",
            case="stiff-300",
            pacing="realtime",
            duration_s=20.0,
            microphone=True,
            microphone_x_m=X_MIC,
            microphone_window_m=WINDOW,
            microphone_rails=1,
        ),  # fmt: skip
        "simulator",
    )
    sim.wait_for("streaming", 120)

    with H.RosNode("mic_param_client") as rn:
        client = rn.node.create_client(SetParameters, "/rollnoise/simulator/set_parameters")

        def set_param(name, value):
            v = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)
            return rn.call(client, SetParameters.Request(parameters=[ParameterMsg(name=name, value=v)]), 60)

        res = set_param("pad_stiffness_npm", 500e6).results[0]
        assert not res.successful
        assert "cannot change at run time with a microphone" in res.reason, res.reason
        assert set_param("speed_kmh", 250.0).results[0].successful
    sim.wait_for("scenario changed from sample", 60)
    sim.signal(signal.SIGINT)
    assert sim.wait(30) == 0, sim.output()
