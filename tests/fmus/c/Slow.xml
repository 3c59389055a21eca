<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Slow" guid="{4d7e2a90-5c1b-4f3e-8a62-slow00000001}"
                     description="fmi2DoStep sleeps delay seconds of wall time from t = slow_from on"
                     variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="Slow" canHandleVariableCommunicationStepSize="true"/>
  <UnitDefinitions>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.05"/>
  <ModelVariables>
    <ScalarVariable name="delay" valueReference="0" causality="parameter" variability="fixed" initial="exact">
      <Real start="0" unit="s"/>
    </ScalarVariable>
    <ScalarVariable name="slow_from" valueReference="1" causality="parameter" variability="fixed" initial="exact">
      <Real start="0" unit="s"/>
    </ScalarVariable>
    <ScalarVariable name="y" valueReference="2" causality="output" variability="continuous" initial="calculated">
      <Real unit="s"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="3" dependencies=""/></Outputs>
    <InitialUnknowns><Unknown index="3" dependencies=""/></InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
