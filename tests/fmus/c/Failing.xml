<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Failing" guid="{6b0c51b4-3f2e-4a57-9a1e-failing00001}"
                     description="fmi2DoStep returns fail_status from t = fail_time on"
                     variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="Failing" canHandleVariableCommunicationStepSize="true"/>
  <UnitDefinitions>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <DefaultExperiment startTime="0" stopTime="10" stepSize="0.5"/>
  <ModelVariables>
    <ScalarVariable name="fail_time" valueReference="0" causality="parameter" variability="fixed" initial="exact">
      <Real start="3" unit="s"/>
    </ScalarVariable>
    <ScalarVariable name="y" valueReference="1" causality="output" variability="continuous" initial="calculated">
      <Real unit="s"/>
    </ScalarVariable>
    <ScalarVariable name="fail_status" valueReference="2" causality="parameter" variability="fixed" initial="exact">
      <Integer start="3"/>
    </ScalarVariable>
    <ScalarVariable name="u" valueReference="3" causality="input" variability="continuous">
      <Real start="0"/>
    </ScalarVariable>
    <ScalarVariable name="echo" valueReference="4" causality="output" variability="continuous" initial="calculated">
      <Real/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="2" dependencies=""/><Unknown index="5" dependencies="4"/></Outputs>
    <InitialUnknowns><Unknown index="2" dependencies=""/><Unknown index="5" dependencies="4"/></InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
