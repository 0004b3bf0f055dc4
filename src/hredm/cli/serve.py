"""``hredm serve``: the service and its browser console."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer

from hredm.cli._errors import reports_errors
from hredm.errors import ConfigError


@reports_errors
def serve(
    host: str | None = typer.Option(None, "--host", help="Address to bind (default: 127.0.0.1, or HREDM_HOST)."),
    port: int | None = typer.Option(None, "--port", help="TCP port (default: 8765, or HREDM_PORT)."),
    db: str | None = typer.Option(
        None, "--db", help="The memory: an SQLite file or a postgresql:// URL (default: hredm.db, or HREDM_DB)."
    ),
    catalog: str | None = typer.Option(
        None, "--behaviors", help="Behavior catalog of new sessions (default: simulation, or HREDM_CATALOG)."
    ),
    prior: Path | None = typer.Option(
        None, "--prior", help="Population prior (hredm policy prior) for new users of the personalised learner."
    ),
    robot: str | None = typer.Option(
        None, "--robot", help="Zenoh endpoint of a robot (hredm robot serve); default: the house inside the service."
    ),
    robot_prefix: str | None = typer.Option(None, "--robot-prefix", help="The robot's ROS namespace on the bus."),
    ros_transport: str | None = typer.Option(
        None,
        "--ros-transport",
        help="How the robot is reached: bridge (zenoh-bridge-ros2dds) or rmw_zenoh (default: bridge).",
    ),
    domain_id: int | None = typer.Option(
        None, "--domain-id", help="ROS domain id, with --ros-transport rmw_zenoh (default: 0)."
    ),
    robot_router: str | None = typer.Option(
        None, "--robot-router", help="A Zenoh router with named robots (hredm robot serve --name); one per session."
    ),
    robot_microphone: bool = typer.Option(
        False,
        "--robot-microphone",
        help="Hear the robot's own microphone (its audio topic) for users who answer by voice (default: off, or "
        "HREDM_ROBOT_MICROPHONE); only on a bus where nobody else may publish it.",
    ),
    robot_camera: bool = typer.Option(
        False,
        "--robot-camera",
        help="Let camera sessions on a robot take their frames from its own camera (camera: robot; default: off, "
        "or HREDM_ROBOT_CAMERA); only on a bus where nobody else may publish it.",
    ),
    robot_camera_topic: list[str] | None = typer.Option(
        None,
        "--robot-camera-topic",
        help="The robot's camera topic in its namespace: TOPIC for every robot, NAME=TOPIC for one (repeat for more; "
        "default: camera/image_raw/compressed).",
    ),
    ssl_certfile: Path | None = typer.Option(None, "--ssl-certfile", help="TLS certificate: serve HTTPS and WSS."),
    ssl_keyfile: Path | None = typer.Option(None, "--ssl-keyfile", help="TLS private key (with --ssl-certfile)."),
    allow_insecure_remote: bool = typer.Option(
        False, "--allow-insecure-remote", help="Bind beyond loopback without TLS (tokens cross the network in clear)."
    ),
    detector: str | None = typer.Option(
        None,
        "--detector",
        help="Face detector of camera sessions: retinaface or haar (default: retinaface, or HREDM_DETECTOR).",
    ),
    detect_width: int | None = typer.Option(
        None, "--detect-width", help="Width of the frame the detector scans (default: its own, or HREDM_DETECT_WIDTH)."
    ),
    zooms: str | None = typer.Option(
        None,
        "--zooms",
        help="Crops per face, their readings averaged (default: 1,1.08,1.16, or HREDM_ZOOMS); 1: one crop.",
    ),
    recognitions_per_second: float | None = typer.Option(
        None,
        "--recognitions-per-second",
        help="How often a camera session recognises each face, at most (default 15, or "
        "HREDM_RECOGNITIONS_PER_SECOND); 0: on every frame.",
    ),
    emotion_model: Path | None = typer.Option(
        None,
        "--emotion-model",
        help="Emotion model of camera sessions, an ONNX file from hredm emotion export (default: the shipped one, "
        "or HREDM_EMOTION_MODEL).",
    ),
    questionnaires: list[Path] | None = typer.Option(
        None, "--questionnaire", help="A questionnaire file studies may name (repeat for more; docs/study.md)."
    ),
) -> None:
    """Run the HREDM service: REST API, a WebSocket per session, and the console at http://HOST:PORT/.

    Every option not given comes from its HREDM_* environment variable, else its default. The API token is
    HREDM_API_TOKEN (16 characters at least), or one made on first start and printed once (its hash is kept
    beside the database).
    """
    import uvicorn
    from pydantic import ValidationError

    from hredm.service.app import create_app
    from hredm.service.settings import Settings

    given: dict[str, Any] = {
        "host": host,
        "port": port,
        "db": db,
        "catalog": catalog,
        "prior": prior,
        "robot_connect": robot,
        "robot_prefix": robot_prefix,
        "robot_transport": ros_transport,
        "robot_domain_id": domain_id,
        "robot_router": robot_router,
        "robot_microphone": robot_microphone or None,
        "robot_camera": robot_camera or None,
        "robot_camera_topic": robot_camera_topic or None,
        "ssl_certfile": ssl_certfile,
        "ssl_keyfile": ssl_keyfile,
        "allow_insecure_remote": allow_insecure_remote or None,
        "detector": detector,
        "detect_width": detect_width,
        "zooms": zooms,
        "recognitions_per_second": recognitions_per_second,
        "emotion_model": emotion_model,
        "questionnaires": questionnaires or None,
    }
    try:
        settings = Settings(**{k: v for k, v in given.items() if v is not None})
    except ValidationError as exc:
        problems = "; ".join(f"{'.'.join(str(p) for p in e['loc'])}: {e['msg']}" for e in exc.errors())
        raise ConfigError(f"invalid settings: {problems}") from None
    if settings.robot_connect and settings.robot_router:
        raise ConfigError("--robot drives one robot, --robot-router a fleet of named ones: give one of them")
    if (settings.ssl_certfile is None) != (settings.ssl_keyfile is None):
        raise ConfigError("--ssl-certfile and --ssl-keyfile go together")
    if not settings.loopback and not settings.tls:
        if not settings.allow_insecure_remote:
            raise ConfigError(
                f"binding to {settings.host} (beyond loopback) without TLS sends the API token in clear text: "
                "give --ssl-certfile and --ssl-keyfile, or --allow-insecure-remote on a network you trust"
            )
        typer.echo(f"warning: serving on {settings.host} without TLS; tokens cross the network in clear text", err=True)
    app = create_app(settings)
    url = f"{'https' if settings.tls else 'http'}://{settings.host}:{settings.port}/"
    if app.state.new_token:
        typer.echo(f"API token (shown once, keep it): {app.state.new_token}", err=True)
        typer.echo(f"console: {url}#token={app.state.new_token}", err=True)
    else:
        # The token is not printed again (it is a secret); the console opens with it in the URL's fragment.
        typer.echo(
            f"console: {url}#token=<your token> (HREDM_API_TOKEN, or the one printed on first start; "
            "or paste it into the console's token field)",
            err=True,
        )
    uvicorn.run(
        app,
        host=settings.host,
        port=settings.port,
        log_level="warning",
        access_log=False,  # no URL, header or body of a request is ever logged
        ws_max_size=settings.max_frame_bytes + 1024,
        ssl_certfile=str(settings.ssl_certfile) if settings.ssl_certfile else None,
        ssl_keyfile=str(settings.ssl_keyfile) if settings.ssl_keyfile else None,
    )
