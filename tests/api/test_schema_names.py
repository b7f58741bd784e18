"""One name per model in the OpenAPI schema.

Two pydantic models of one ``__name__`` (the edit's input ``ParameterChange`` of the API and the diff's
output ``ParameterChange`` of ``calib_store.diff`` were both) get disambiguated names in the schema
(``ParameterChange-Input`` / ``-Output``, or module paths such as ``backend__api__x__Name``) while their
``title`` stays the same, and client generators that name classes by title (openapi-python-client) merge
or drop them.  So: every component schema's name is a plain identifier that is also its title, and no two
models or enums used by the routes share a name.
"""

from __future__ import annotations

import enum
import typing
from collections import defaultdict

from fastapi.routing import APIRoute
from pydantic import BaseModel

from backend.main import create_app


def _classes(tp, seen: set[type]) -> None:
    """Every pydantic model and enum in the annotation ``tp``, the fields of the models included."""
    if isinstance(tp, type) and issubclass(tp, BaseModel | enum.Enum):
        if tp in seen:
            return
        seen.add(tp)
        if issubclass(tp, BaseModel):
            for field in tp.model_fields.values():
                _classes(field.annotation, seen)
        return
    for arg in typing.get_args(tp):
        _classes(arg, seen)


def _api_routes(routes):
    """The API routes, those of included routers too (FastAPI >= 0.16x keeps an included router whole,
    as ``original_router``; before, its routes were copied into the app's)."""
    for route in routes:
        if isinstance(route, APIRoute):
            yield route
        included = getattr(route, "original_router", None)
        if included is not None:
            yield from _api_routes(included.routes)


def api_classes(app) -> set[type]:
    """The models and enums the routes read or answer with: bodies, parameters, responses and their fields."""
    seen: set[type] = set()
    for route in _api_routes(app.routes):
        stack = [route.dependant]  # the route's parameters and those of its dependencies
        while stack:
            dep = stack.pop()
            stack += dep.dependencies
            for param in [*dep.body_params, *dep.query_params, *dep.path_params, *dep.header_params]:
                _classes(param.field_info.annotation, seen)
        _classes(route.response_model, seen)
        for response in route.responses.values():
            _classes(response.get("model"), seen)
    return seen


def test_component_names_are_plain_and_their_titles():
    app = create_app()
    schemas = app.openapi()["components"]["schemas"]
    mangled = sorted(name for name in schemas if not name.isidentifier() or "__" in name)
    assert not mangled, f"disambiguated schema names (two models of one name?): {mangled}"
    retitled = sorted(f"{name} (title {s['title']!r})" for name, s in schemas.items() if s.get("title", name) != name)
    assert not retitled, retitled


def test_no_two_api_models_share_a_name():
    app = create_app()
    classes = api_classes(app)
    names = {c.__name__ for c in classes}
    # the walk is not blind: request bodies, nested fields, responses, query enums
    assert {"CreateVersion", "ParameterEdit", "Diff", "ParameterChange", "CellChange", "ExportFormat"} <= names
    by_name = defaultdict(set)
    for c in classes:
        by_name[c.__name__].add(f"{c.__module__}.{c.__qualname__}")
    shared = {name: sorted(where) for name, where in by_name.items() if len(where) > 1}
    assert not shared, f"models used by the API that share a name (rename one): {shared}"
    # and each of them has its schema under its own name
    schemas = app.openapi()["components"]["schemas"]
    models = {c.__name__ for c in classes if issubclass(c, BaseModel)}
    assert models <= set(schemas), sorted(models - set(schemas))
