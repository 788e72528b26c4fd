"""Validate a FHIR R4 Bundle with the fhir.resources package (R4B models).

Usage: validate_fhir.py BUNDLE.json

Validates the Bundle as a whole and every entry's resource on its own with the model class of
its resourceType (types, cardinalities, required elements), checks every coded element bound
to a required value set against the codes the package's models list for it (pydantic alone
does not: `lifecycleStatus: "bogus"` would pass), checks that every reference inside the
Bundle names an entry's fullUrl (the Bundle stands alone), and prints a JSON summary:
{"resources": {type: count}, "count": n}.
Exits 1 with the validation errors on stderr when anything is invalid.
"""
import json
import sys

from pydantic import BaseModel

from fhir.resources.R4B import get_fhir_model_class
from fhir.resources.R4B.bundle import Bundle


def references(value):
    """Every `reference` string anywhere in a JSON value."""
    if isinstance(value, dict):
        for key, item in value.items():
            if key == "reference" and isinstance(item, str):
                yield item
            else:
                yield from references(item)
    elif isinstance(value, list):
        for item in value:
            yield from references(item)


def bound_codes(model, path):
    """Errors for codes outside the required value sets the models declare (`enum_values`)."""
    errors = []
    for name, field in type(model).model_fields.items():
        value = getattr(model, name, None)
        if value is None:
            continue
        extra = field.json_schema_extra or {}
        allowed = extra.get("enum_values") if isinstance(extra, dict) else None
        values = value if isinstance(value, list) else [value]
        if allowed and "+" not in allowed:
            for v in values:
                if isinstance(v, str) and v not in allowed:
                    errors.append(f"{path}.{name}: {v!r} is not one of {allowed}")
        for i, v in enumerate(values):
            if isinstance(v, BaseModel):
                errors.extend(bound_codes(v, f"{path}.{name}[{i}]"))
    return errors


def main(path):
    with open(path, encoding="utf-8") as f:
        data = json.load(f)
    errors = []
    try:
        Bundle.model_validate(data)
    except Exception as e:  # pydantic's ValidationError, or a FHIR element error
        errors.append(f"Bundle: {e}")
    counts = {}
    full_urls = set()
    for i, entry in enumerate(data.get("entry", [])):
        resource = entry.get("resource", {})
        kind = resource.get("resourceType", "?")
        counts[kind] = counts.get(kind, 0) + 1
        full_urls.add(entry.get("fullUrl"))
        try:
            model = get_fhir_model_class(kind).model_validate(resource)
        except Exception as e:
            errors.append(f"entry[{i}] {kind}: {e}")
        else:
            errors.extend(bound_codes(model, f"entry[{i}] {kind}"))
    for ref in references(data):
        if ref not in full_urls:
            errors.append(f"reference {ref} names no entry of the Bundle")
    if errors:
        print("\n".join(errors), file=sys.stderr)
        sys.exit(1)
    print(json.dumps({"resources": counts, "count": sum(counts.values())}))


if __name__ == "__main__":
    main(sys.argv[1])
