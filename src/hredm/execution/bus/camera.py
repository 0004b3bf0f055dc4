"""The robot's camera on the bus: its topic, a subscriber of it, and the simulated robot's camera that publishes one.

The topic is a name in the robot's namespace, ``camera/image_raw/compressed`` by default (image_transport's
compressed transport of ``camera/image_raw``). Its type follows image_transport's naming: a name whose last part is
``compressed`` carries ``sensor_msgs/msg/CompressedImage``, any other ``sensor_msgs/msg/Image``
(:func:`camera_type`). Through zenoh-bridge-ros2dds the key is the namespace and the name
(``robot1/camera/image_raw/compressed``); through rmw_zenoh it carries the type and its hash
(``0/robot1/camera/image_raw/compressed/sensor_msgs::msg::dds_::CompressedImage_/RIHS01_…``), and the subscriber
declares its liveliness token, so that the robot's ROS graph counts it (image_transport publishes a transport only
while it has subscribers).
"""

from __future__ import annotations

import contextlib
import logging
import threading
import time
from collections.abc import Callable
from typing import Any

from hredm.errors import ConfigError
from hredm.execution import images
from hredm.execution.bus.keys import PREFIX, RosLink
from hredm.execution.bus.session import BusConfig
from hredm.execution.messages import COMPRESSED_IMAGE, IMAGE, Stamp
from hredm.execution.rmw_zenoh import EntityKind

log = logging.getLogger("hredm.bus")
CAMERA_TOPIC = "camera/image_raw/compressed"
DEFAULT_FPS = 15.0  # the simulated camera's rate where its source has none (an image folder), as the console's
MAX_CACHE_BYTES = 64 * 1024 * 1024  # encoded frames of a source kept for its next passes, at most


def check_topic(topic: str) -> str:
    """A camera topic: a ROS 2 name relative to the robot's namespace (tokens between slashes).

    Raises:
        ConfigError: If it is not one.
    """
    if not isinstance(topic, str) or len(topic) > 200 or not PREFIX.fullmatch(topic):
        raise ConfigError(
            f"camera topic {str(topic)[:60]!r}: expected a ROS 2 name relative to the robot's namespace, tokens "
            "between slashes (each a letter, then letters, digits or _; no __), for example camera/image_raw/compressed"
        )
    return topic


def camera_type(topic: str) -> str:
    """The message type of a camera topic, by image_transport's naming: ``…/compressed`` is a CompressedImage,
    anything else an Image."""
    return COMPRESSED_IMAGE if check_topic(topic).rsplit("/", 1)[-1] == "compressed" else IMAGE


def _tokens(session: Any, link: RosLink, kind: EntityKind, topic: str) -> list[Any]:
    """rmw_zenoh: a node of its own (id 1, beside the navigator's 0) with one camera endpoint (best effort, as
    ROS 2's sensor-data profile)."""
    from hredm.execution import rmw_zenoh

    rmw = link.rmw
    if rmw is None:
        return []
    zid = str(session.info.zid())
    endpoint = rmw.endpoint(kind, (topic, camera_type(topic), rmw_zenoh.QoS(reliable=False, depth=5)))
    keys = [
        rmw_zenoh.node_token_key(rmw.domain_id, zid, 1, rmw.namespace, rmw.node_name),
        rmw_zenoh.endpoint_token_key(rmw.domain_id, zid, 1, 1, rmw.namespace, rmw.node_name, endpoint),
    ]
    return rmw_zenoh.declare_tokens(session, keys)


class CameraSubscriber:
    """Receives the robot's camera: ``on_sample(payload, received)`` is called on Zenoh's thread with each
    message's bytes and its arrival (``time.monotonic()``); keep it short (decode elsewhere).

    Args:
        session: An open Zenoh session.
        config: The robot's namespace and transport.
        topic: The camera's topic in that namespace.
        on_sample: Called for each message.
    """

    def __init__(self, session: Any, config: BusConfig, topic: str, on_sample: Callable[[bytes, float], None]) -> None:
        self.topic, self.type_name = check_topic(topic), camera_type(topic)
        link = RosLink(config, "hredm_camera")
        self.key = link.typed_key(topic, self.type_name)

        def receive(sample: Any) -> None:
            try:
                on_sample(sample.payload.to_bytes(), time.monotonic())
            except Exception:  # on Zenoh's thread: a bug must not vanish into its log
                log.exception("a camera message could not be taken")

        self._entities = [session.declare_subscriber(self.key, receive)]
        self._entities += _tokens(session, link, EntityKind.SUBSCRIPTION, topic)

    def close(self) -> None:
        for entity in self._entities:
            with contextlib.suppress(Exception):
                entity.undeclare()
        self._entities = []


class CameraPublisher:
    """The simulated robot's camera: the frames of a video file, an image or a folder of images (any source of
    :func:`~hredm.perception.sources.open_source`), published over and over on the camera's topic at the source's
    rate (a video's own; ``DEFAULT_FPS`` for images), each stamped by ``clock`` when it is sent. A CompressedImage
    topic gets JPEG (``"rgb8; jpeg compressed bgr8"``, as compressed_image_transport writes it; or PNG), any other
    an ``rgb8`` Image. A thread of its own; :meth:`close` stops it.

    Args:
        session: An open Zenoh session (the robot's).
        config: The robot's namespace and transport.
        source: A video file, an image, a folder of images, or a camera index.
        topic: The camera's topic.
        fps: Frames a second (default: the source's).
        quality: JPEG quality.
        codec: ``jpeg`` or ``png`` (a CompressedImage topic).
        clock: The stamp of each frame (default: the wall clock, as a robot's camera driver stamps).
        loop: Start the source again when it ends.
    """

    def __init__(
        self,
        session: Any,
        config: BusConfig,
        source: str,
        topic: str = CAMERA_TOPIC,
        fps: float | None = None,
        quality: int = 80,
        codec: str = "jpeg",
        clock: Callable[[], Stamp] = Stamp.now,
        loop: bool = True,
        frame_id: str = "camera",
    ) -> None:
        from hredm.perception.sources import VideoSource, open_source

        if fps is not None and not 0 < fps <= 120:
            raise ConfigError(f"camera rate {fps}: expected more than 0 and at most 120 frames a second")
        if codec not in images.CODECS:
            raise ConfigError(f"camera codec {codec!r}: expected jpeg or png")
        self.topic, self.type_name = check_topic(topic), camera_type(topic)
        self.source_spec, self.quality, self.codec, self.clock, self.loop = source, quality, codec, clock, loop
        self.frame_id = frame_id
        first = open_source(source)  # a missing or unreadable source is an error now, not in the thread
        self._first: Any = first
        self.fps = float(fps or (first.fps if isinstance(first, VideoSource) else DEFAULT_FPS))
        self.live = source.isdigit()  # a camera: never cached, never restarted
        link = self.link = RosLink(config, "robot_camera")
        self.key = link.typed_key(topic, self.type_name)
        self._publisher = session.declare_publisher(self.key)
        self._tokens = _tokens(session, link, EntityKind.PUBLISHER, topic)
        self.published = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="robot-camera", daemon=True)
        self._thread.start()

    def _item(self, image: Any) -> Any:
        """What a frame is published from: its encoded file (a CompressedImage), or its RGB array (an Image)."""
        return images.encode_file(image, self.codec, self.quality) if self.type_name == COMPRESSED_IMAGE else image

    def _frames(self) -> Any:
        """Each frame's published body (an encoded file, or the RGB array for an Image topic), pass after pass;
        a finite source's are kept after its first pass (up to :data:`MAX_CACHE_BYTES`)."""
        from hredm.perception.sources import open_source

        cache: list[Any] | None = [] if not self.live else None
        size = 0
        source, self._first = self._first, None
        while not self._stop.is_set():
            with source:
                for frame in source:
                    if self._stop.is_set():
                        return
                    item = self._item(frame.image)
                    if cache is not None:
                        size += len(item) if isinstance(item, bytes) else item.nbytes
                        if size <= MAX_CACHE_BYTES:
                            cache.append(item)
                        else:
                            cache = None
                    yield item
            if not self.loop or self.live:
                return
            if cache:
                break
            source = open_source(self.source_spec)
        while cache and not self._stop.is_set():
            yield from cache

    def _run(self) -> None:
        period, next_at = 1.0 / self.fps, time.monotonic()
        try:
            for item in self._frames():
                wait = next_at - time.monotonic()
                if wait > 0 and self._stop.wait(wait):
                    return
                next_at = max(next_at + period, time.monotonic() - period)  # late: no burst to catch up
                self._publish(item)
        except Exception:
            log.exception("the simulated camera stopped")
        finally:
            if self._first is not None:
                self._first.close()

    def _publish(self, item: Any) -> None:
        stamp = self.clock()
        if self.type_name == COMPRESSED_IMAGE:
            data = images.compressed_image(item, stamp, f"rgb8; {self.codec} compressed bgr8", self.frame_id)
        else:
            data = images.raw_image(item, stamp, "rgb8", self.frame_id)
        attachment = self.link.attachment()
        self._publisher.put(data, **({"attachment": attachment} if attachment else {}))
        self.published += 1

    def close(self) -> None:
        """Stop publishing and withdraw the camera from the bus."""
        self._stop.set()
        if self._thread is not threading.current_thread():
            self._thread.join(5)
        for entity in (*self._tokens, self._publisher):
            with contextlib.suppress(Exception):
                entity.undeclare()
