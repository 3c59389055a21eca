<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="Lag3" instantiationToken="{5a7d2c1e-3b44-4f0e-8e21-0c0ffee1a903}"
                     description="first-order lag x' = (u - x) / T, y = x + k u; a check fixture (FMI 3.0)"
                     variableNamingConvention="flat">
  <CoSimulation modelIdentifier="Lag3" canHandleVariableCommunicationStepSize="true"
                canGetAndSetFMUState="true" canSerializeFMUState="true"/>
  <UnitDefinitions>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <DefaultExperiment startTime="0" stopTime="2" stepSize="0.01"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous" unit="s"/>
    <Float64 name="k" valueReference="1" causality="parameter" variability="fixed" start="2"/>
    <Float64 name="u" valueReference="2" causality="input" start="1"/>
    <Float64 name="x" valueReference="3" causality="output" initial="calculated"/>
    <Float64 name="y" valueReference="4" causality="output" initial="calculated"/>
    <Float64 name="x0" valueReference="5" causality="parameter" variability="fixed" start="0.5"/>
    <Float64 name="T" valueReference="6" causality="parameter" variability="fixed" start="0.3" unit="s" min="0.001"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="3" dependencies=""/>
    <Output valueReference="4" dependencies="2"/>
    <InitialUnknown valueReference="3" dependencies="5"/>
    <InitialUnknown valueReference="4" dependencies="1 2 5"/>
  </ModelStructure>
</fmiModelDescription>
