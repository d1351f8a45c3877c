"""``modelDescription.xml`` of an exported controller's FMI 2.0 Co-Simulation FMU.

Written from the variables of :func:`~acm_design.outputs.export_fmu_sources.fmu_variables`:
fmiVersion 2.0, ``variableNamingConvention="structured"``, one ``CoSimulation``
element (``canHandleVariableCommunicationStepSize="false"``: the communication step
is the sample period), the units rad, rad/s, N.m and s with their SI base units, a
default experiment over the reference's horizon at T, the source files, and the
model structure: each output ``tau[i]`` depends on the inputs its torque depends on
(the structural Jacobian of the step, direct feedthrough), every calculated
parameter is an initial unknown without dependencies.
"""

from __future__ import annotations

from xml.sax.saxutils import escape, quoteattr

#: unit name -> its SI base-unit exponents (FMI 2.0 BaseUnit attributes)
UNITS = {
    "rad": {"rad": 1},
    "rad/s": {"s": -1, "rad": 1},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "s": {"s": 1},
}


def _attrs(**values) -> str:
    """`` key="value"`` pairs, quoted and escaped (None: left out)."""
    return "".join(f" {k}={quoteattr(str(v))}" for k, v in values.items() if v is not None)


def _number(x: float) -> str:
    """A double as text that reads back to the same float."""
    return repr(float(x))


def model_description(
    layout, variables, guid: str, sources, dependencies: dict, experiment: tuple
) -> str:
    """The text of ``modelDescription.xml``.

    Parameters
    ----------
    layout : CLayout
        The export's layout (name, description, generator, sample time).
    variables : list of Variable
        Every variable, in value-reference order.
    guid : str
        The FMU's GUID.
    sources : sequence of str
        The C files under ``sources/`` an importer compiles (no headers).
    dependencies : dict of str to list of str
        Output name -> the input names it depends on.
    experiment : (float, float)
        The default experiment's start and stop time [s].

    Returns
    -------
    str
    """
    head = _attrs(
        fmiVersion="2.0",
        modelName=layout.name,
        guid=guid,
        description=f"{layout.description} ({layout.method}), sampled at "
        f"{layout.rate_hz:g} Hz, environment {layout.environment}",
        generationTool=layout.generator,
        variableNamingConvention="structured",
        numberOfEventIndicators="0",
    )
    lines = ['<?xml version="1.0" encoding="UTF-8"?>', f"<fmiModelDescription{head}>"]
    lines += _co_simulation(layout.name, sources)
    lines += _unit_definitions()
    lines += [
        "  <LogCategories>",
        '    <Category name="logStatusError" description="errors, always logged"/>',
        '    <Category name="logAll" description="everything else (fmi2SetDebugLogging)"/>',
        "  </LogCategories>",
        "  <DefaultExperiment"
        + _attrs(
            startTime=_number(experiment[0]),
            stopTime=_number(experiment[1]),
            stepSize=_number(layout.sample_time),
        )
        + "/>",
        "  <ModelVariables>",
    ]
    for v in variables:
        lines += _scalar_variable(v)
    lines.append("  </ModelVariables>")
    lines += _model_structure(variables, dependencies)
    lines += ["</fmiModelDescription>", ""]
    return "\n".join(lines)


def _co_simulation(name: str, sources) -> list[str]:
    """The ``CoSimulation`` element with its source files."""
    caps = _attrs(
        modelIdentifier=name,
        needsExecutionTool="false",
        canHandleVariableCommunicationStepSize="false",
        canInterpolateInputs="false",
        maxOutputDerivativeOrder="0",
        canRunAsynchronuously="false",
        canBeInstantiatedOnlyOncePerProcess="false",
        canNotUseMemoryManagementFunctions="false",
        canGetAndSetFMUstate="false",
        canSerializeFMUstate="false",
        providesDirectionalDerivative="false",
    )
    files = [f"      <File{_attrs(name=f)}/>" for f in sources]
    return [f"  <CoSimulation{caps}>", "    <SourceFiles>", *files, "    </SourceFiles>",
            "  </CoSimulation>"]  # fmt: skip


def _unit_definitions() -> list[str]:
    """The ``UnitDefinitions`` element (:data:`UNITS`)."""
    lines = ["  <UnitDefinitions>"]
    for unit, base in UNITS.items():
        lines.append(f"    <Unit{_attrs(name=unit)}><BaseUnit{_attrs(**base)}/></Unit>")
    lines.append("  </UnitDefinitions>")
    return lines


def _scalar_variable(v) -> list[str]:
    """One ``ScalarVariable`` with its ``Real`` element (and the value of a gain, as a comment)."""
    initial = "calculated" if v.causality in ("output", "calculatedParameter") else None
    if v.causality == "parameter":
        initial = "exact"
    head = _attrs(
        name=v.name,
        valueReference=v.vr,
        description=v.description,
        causality=v.causality,
        variability=v.variability,
        initial=initial,
    )
    real = _attrs(unit=v.unit or None, start=None if v.start is None else _number(v.start))
    comment = [] if v.value is None else [f"    <!-- {escape(v.name)} = {_number(v.value)} -->"]
    return [
        *comment,
        f"    <ScalarVariable{head}>",
        f"      <Real{real}/>",
        "    </ScalarVariable>",
    ]


def _model_structure(variables, dependencies: dict) -> list[str]:
    """``Outputs`` (with their dependencies) and ``InitialUnknowns`` (outputs, calculated
    parameters), by 1-based index of ``ModelVariables``."""
    index = {v.name: i + 1 for i, v in enumerate(variables)}

    def unknown(v):
        if v.causality == "calculatedParameter":
            return f'    <Unknown index="{index[v.name]}" dependencies=""/>'
        deps = [index[d] for d in dependencies[v.name]]
        kinds = " ".join("dependent" for _ in deps)
        return (
            f'    <Unknown index="{index[v.name]}" dependencies="{" ".join(map(str, deps))}" '
            f'dependenciesKind="{kinds}"/>'
        )

    outputs = [unknown(v) for v in variables if v.causality == "output"]
    initial = [unknown(v) for v in variables if v.causality in ("output", "calculatedParameter")]
    return ["  <ModelStructure>", "    <Outputs>", *["  " + u for u in outputs], "    </Outputs>",
            "    <InitialUnknowns>", *["  " + u for u in initial], "    </InitialUnknowns>",
            "  </ModelStructure>"]  # fmt: skip
