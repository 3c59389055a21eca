<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="Gain3" instantiationToken="{c0ffee00-0000-4000-8000-000000000003}"
                     description="y = k u, FMI 3.0">
  <CoSimulation modelIdentifier="Gain3" canHandleVariableCommunicationStepSize="true"/>
  <DefaultExperiment startTime="0" stopTime="10" stepSize="0.1"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Float64 name="k" valueReference="1" causality="parameter" variability="fixed" start="2"/>
    <Float64 name="u" valueReference="2" causality="input" start="0"/>
    <Float64 name="y" valueReference="3" causality="output"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="3" dependencies="2"/>
    <InitialUnknown valueReference="3" dependencies="2"/>
  </ModelStructure>
</fmiModelDescription>
