<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Hostile" guid="{6b0c51b4-3f2e-4a57-9a1e-hostile00001}"
                     description="fmi2DoStep (or fmi2GetReal, fmi2SetReal) calls exit(0), abort(), writes through a null pointer, spins or refuses from t = misbehave_time on"
                     variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="Hostile" canHandleVariableCommunicationStepSize="true"/>
  <UnitDefinitions>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <DefaultExperiment startTime="0" stopTime="2" stepSize="0.01"/>
  <ModelVariables>
    <ScalarVariable name="misbehave_time" valueReference="0" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.5" unit="s"/>
    </ScalarVariable>
    <ScalarVariable name="y" valueReference="1" causality="output" variability="continuous" initial="calculated">
      <Real unit="s"/>
    </ScalarVariable>
    <ScalarVariable name="mode" valueReference="2" causality="parameter" variability="fixed" initial="exact"
                    description="0 behave, 1 exit(0), 2 abort(), 3 write through a null pointer, 4 spin forever, 5 sleep 0.1 s each call, 6 refuse (fmi2Error)">
      <Integer start="0"/>
    </ScalarVariable>
    <ScalarVariable name="misbehave_in" valueReference="3" causality="parameter" variability="fixed" initial="exact"
                    description="the call that misbehaves: 0 fmi2DoStep, 1 fmi2GetReal, 2 fmi2SetReal">
      <Integer start="0" min="0" max="2"/>
    </ScalarVariable>
    <ScalarVariable name="u" valueReference="4" causality="input" variability="continuous">
      <Real start="0"/>
    </ScalarVariable>
    <ScalarVariable name="warn_time" valueReference="5" causality="parameter" variability="fixed" initial="exact"
                    description="the first fmi2DoStep from then on logs a warning (negative: never)">
      <Real start="-1" unit="s"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="2" dependencies="5"/></Outputs>
    <InitialUnknowns><Unknown index="2" dependencies=""/></InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
