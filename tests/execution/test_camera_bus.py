"""The robot's camera on the bus: its keys through zenoh-bridge-ros2dds and rmw_zenoh (with the type hashes ROS 2
Jazzy publishes and liveliness tokens, so the robot's graph counts hredm's subscription), and the simulated robot's
camera (``hredm robot serve --camera``): a video at its own rate, looped; images at 15 frames a second; raw or
compressed as the topic's name says."""

import threading
import time

import numpy as np
import pytest

from hredm.errors import ConfigError, DataFileError
from hredm.execution import images, messages
from hredm.execution.bus.camera import CAMERA_TOPIC, CameraPublisher, CameraSubscriber, camera_type, check_topic
from hredm.execution.bus.keys import RosLink
from hredm.execution.bus.session import BusConfig, open_session
from hredm.execution.messages import Stamp
from tests.execution.helpers import free_port
from tests.execution.test_router import wait_for
from tests.perception.videos import head_frames, write_video

# The type hashes of ROS 2 Jazzy (``ros2 topic info -v``; also in rmw_zenoh users' captures).
COMPRESSED_HASH = "RIHS01_15640771531571185e2efc8a100baf923961a4d15d5569652e6cb6691e8e371a"
IMAGE_HASH = "RIHS01_d31d41a9a4c4bc8eae9be757b0beed306564f7526c88ea6a4588fb9582527d47"


def test_the_camera_topics_type_follows_image_transports_names():
    assert camera_type(CAMERA_TOPIC) == messages.COMPRESSED_IMAGE
    assert camera_type("front/image_raw/compressed") == messages.COMPRESSED_IMAGE
    assert camera_type("camera/image_raw") == messages.IMAGE
    assert camera_type("camera/compressed_view") == messages.IMAGE
    for bad in ("/camera/image_raw", "camera/", "camera//raw", "camera/image__raw", "1camera", "a" * 201, ""):
        with pytest.raises(ConfigError):
            check_topic(bad)


def test_the_camera_keys_of_both_transports():
    bridge = RosLink(BusConfig(prefix="robot1"))
    assert bridge.typed_key(CAMERA_TOPIC, messages.COMPRESSED_IMAGE) == "robot1/camera/image_raw/compressed"
    rmw = RosLink(BusConfig(prefix="robot1", ros_transport="rmw_zenoh", domain_id=7))
    assert rmw.typed_key(CAMERA_TOPIC, messages.COMPRESSED_IMAGE) == (
        f"7/robot1/camera/image_raw/compressed/sensor_msgs::msg::dds_::CompressedImage_/{COMPRESSED_HASH}"
    )
    assert rmw.typed_key("camera/image_raw", messages.IMAGE) == (
        f"7/robot1/camera/image_raw/sensor_msgs::msg::dds_::Image_/{IMAGE_HASH}"
    )


def test_over_rmw_zenoh_the_camera_and_its_subscriber_announce_themselves(tmp_path):
    video = write_video(tmp_path / "face.avi", head_frames("still", seconds=0.5))
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    link = BusConfig(prefix="robot1", ros_transport="rmw_zenoh", domain_id=7)
    with (
        open_session(BusConfig(listen=(endpoint,))) as robot,
        open_session(BusConfig(connect=(endpoint,))) as service,
    ):
        seen = []
        publisher = CameraPublisher(robot, link, video)
        subscriber = CameraSubscriber(service, link, CAMERA_TOPIC, lambda data, at: seen.append((data, at)))
        wait_for(lambda: len(seen) >= 3, timeout=20)
        tokens = [str(r.ok.key_expr) for r in service.liveliness().get("@ros2_lv/7/**", timeout=2) if r.ok]
        subscription = [t for t in tokens if "/MS/" in t and "hredm_camera" in t]
        announced = [t for t in tokens if "/MP/" in t and "robot_camera" in t]
        for found in (subscription, announced):
            assert len(found) == 1, tokens
            assert (
                f"%robot1%camera%image_raw%compressed/sensor_msgs::msg::dds_::CompressedImage_/{COMPRESSED_HASH}"
                in (found[0])
            )
        assert subscription[0].endswith("/2::,5:,:,:,,")  # best effort, keep the last 5 (ROS 2's sensor data)
        # each sample carries rmw_zenoh's attachment, and decodes
        frame = images.decode_compressed(seen[-1][0])
        assert frame.image.shape == (480, 640, 3) and frame.frame_id == "camera"
        subscriber.close()
        publisher.close()

        def withdrawn():
            after = [str(r.ok.key_expr) for r in service.liveliness().get("@ros2_lv/7/**", timeout=2) if r.ok]
            return not [t for t in after if "camera" in t]

        wait_for(withdrawn, timeout=10)


def _receive(tmp_path, source, topic=CAMERA_TOPIC, seconds=1.2, **options):
    """What a subscriber hears of a simulated camera for ``seconds``: (message, arrival) pairs."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    heard, lock = [], threading.Lock()

    def keep(data, at):
        with lock:
            heard.append((data, at))

    with (
        open_session(BusConfig(listen=(endpoint,))) as robot,
        open_session(BusConfig(connect=(endpoint,))) as service,
    ):
        subscriber = CameraSubscriber(service, BusConfig(), topic, keep)
        time.sleep(0.3)  # the subscription reaches the robot
        publisher = CameraPublisher(robot, BusConfig(), str(source), topic, **options)
        time.sleep(seconds)
        publisher.close()
        subscriber.close()
    return publisher, list(heard)


def test_the_simulated_camera_plays_a_video_at_its_rate_and_loops_it(tmp_path):
    video = write_video(tmp_path / "short.avi", head_frames("nod", seconds=0.3), fps=20.0)  # 9 frames
    publisher, heard = _receive(tmp_path, video, seconds=1.5)
    assert publisher.fps == 20.0
    assert 22 <= len(heard) <= 32, len(heard)  # 20 a second, the 9 frames over and over
    gaps = np.diff([at for _, at in heard])
    assert 0.03 < float(np.median(gaps)) < 0.07
    frames = [images.decode_compressed(data) for data, _ in heard]
    stamps = [f.stamp.sec + f.stamp.nanosec / 1e9 for f in frames]
    assert (np.diff(stamps) > 0).all()  # stamped when sent, by the wall clock
    assert abs(stamps[-1] - time.time()) < 5
    assert np.array_equal(frames[0].image, frames[9].image)  # looped: the same picture again


def test_the_simulated_camera_shows_a_folder_at_15_frames_a_second_on_a_raw_topic(tmp_path):
    from PIL import Image

    folder = tmp_path / "pictures"
    folder.mkdir()
    colours = [(200, 30, 30), (30, 200, 30), (30, 30, 200)]
    for i, colour in enumerate(colours):
        Image.fromarray(np.full((48, 64, 3), colour, np.uint8)).save(folder / f"{i}.png")
    publisher, heard = _receive(tmp_path, folder, topic="camera/image_raw", seconds=1.0)
    assert publisher.fps == 15.0 and publisher.type_name == messages.IMAGE
    assert 10 <= len(heard) <= 18, len(heard)
    frames = [images.decode_raw(data) for data, _ in heard]
    assert [tuple(f.image[0, 0]) for f in frames[:4]] == [*colours, colours[0]]  # exact (raw rgb8), in order


def test_a_camera_stamped_by_a_clock_of_ones_own(tmp_path):
    video = write_video(tmp_path / "short.avi", head_frames("still", seconds=0.2))
    _, heard = _receive(tmp_path, video, seconds=0.5, clock=lambda: Stamp(0, 0), fps=30.0, codec="png")
    frames = [images.decode_compressed(data) for data, _ in heard]
    assert frames and all(f.stamp == Stamp(0, 0) and f.jpeg is None for f in frames)
    assert messages.decode(heard[0][0], messages.COMPRESSED_IMAGE).format == "rgb8; png compressed bgr8"


def test_a_camera_that_cannot_be_read_is_an_error_at_once(tmp_path, cli):
    with open_session(BusConfig()) as session:
        with pytest.raises(DataFileError):
            CameraPublisher(session, BusConfig(), str(tmp_path / "missing.avi"))
        with pytest.raises(ConfigError):
            CameraPublisher(session, BusConfig(), str(tmp_path), fps=0)
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    result = cli("robot", "serve", "--listen", endpoint, "--camera", tmp_path / "missing.avi")
    assert result.exit_code != 0 and "missing.avi" in result.output
