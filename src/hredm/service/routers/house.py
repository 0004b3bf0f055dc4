"""``/api/house``: the simulated house's map and places."""

from __future__ import annotations

import io

from fastapi import APIRouter, Response

from hredm.execution.house import House
from hredm.service.deps import ServicesDep
from hredm.service.schemas import HouseOut

router = APIRouter(tags=["house"])


@router.get("/house")
def get_house(services: ServicesDep) -> HouseOut:
    house = services.house
    width, height = house.map.size_m
    return HouseOut(
        width=width,
        height=height,
        origin=list(house.map.origin),
        places={n: p.pose.as_dict() for n, p in house.places.items()},
    )


@router.get(
    "/house.png",
    response_class=Response,
    responses={200: {"content": {"image/png": {}}, "description": "The occupancy map as a picture"}},
)
def house_png(services: ServicesDep) -> Response:
    return Response(_house_png(services.house), media_type="image/png")


def _house_png(house: House) -> bytes:
    import numpy as np
    from PIL import Image

    shade = np.where(house.map.occupied, 40, np.where(house.map.free, 255, 180)).astype(np.uint8)
    buffer = io.BytesIO()
    Image.fromarray(shade).save(buffer, format="PNG")
    return buffer.getvalue()
