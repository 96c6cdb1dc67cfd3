"""Prints the layout of every message of the Python mirror, the constants and the codes.

``python3 -m exoteach_types.layout`` prints one fact per line (read by
``shared-types/tests/python_layout.rs``, which compares each with the Rust side)::

    message <Name> <type name> <size> <align>
    field <Name> <field> <offset> <size>
    constant <NAME> <value>
    code <Enum> <name> <value>

``--json`` prints the same as one JSON document. Run it with ``shared-types/python`` on
``PYTHONPATH`` (or the package installed).
"""

import ctypes
import json
import sys

import exoteach_types as wire


def layouts() -> dict:
    """Size, alignment, type name and each field's (name, offset, size) of every message; the
    constants; and every code's (name, value)."""
    messages = {}
    for cls in wire.MESSAGES:
        messages[cls.__name__] = {
            "type_name": cls.type_name(),
            "size": ctypes.sizeof(cls),
            "align": ctypes.alignment(cls),
            "fields": [
                [name, getattr(cls, name).offset, getattr(cls, name).size]
                for name, _ in cls._fields_
            ],
        }
    constants = {
        name: getattr(wire, name)
        for name in ("MAX_JOINTS", "SKILL_NAME_CAP", "JOINT_NAME_CAP", "REASON_CAP",
                     "DEMO_CHUNK_SAMPLES", "MAX_DEMO_SAMPLES", "PLAY_SPEED_MIN",
                     "PLAY_SPEED_MAX", "PLAY_FLAG_FOLLOW", "PLAY_FLAGS", "DEFAULT_INSTANCE", "INSTANCE_NAME_MAX",
                     "SYSTEM_RUNTIME_DIR")
    }
    # Computed in this process's environment, as Rust computes it in the same environment.
    constants["DEFAULT_ROOT_PATH"] = wire.default_root_path()
    codes = {cls.__name__: [[m.name.lower(), int(m)] for m in cls] for cls in wire.CODES}
    return {"messages": messages, "constants": constants, "codes": codes}


def lines(facts: dict) -> list[str]:
    """The facts, one per line (the format the Rust test reads)."""
    out = []
    for name, m in facts["messages"].items():
        out.append(f"message {name} {m['type_name']} {m['size']} {m['align']}")
        out.extend(f"field {name} {f} {off} {size}" for f, off, size in m["fields"])
    out.extend(f"constant {name} {value}" for name, value in facts["constants"].items())
    for enum_name, members in facts["codes"].items():
        out.extend(f"code {enum_name} {name} {value}" for name, value in members)
    return out


if __name__ == "__main__":
    facts = layouts()
    if "--json" in sys.argv[1:]:
        json.dump(facts, sys.stdout, indent=1)
        sys.stdout.write("\n")
    else:
        sys.stdout.write("\n".join(lines(facts)) + "\n")
