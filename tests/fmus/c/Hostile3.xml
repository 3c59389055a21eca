<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="Hostile3" instantiationToken="{c0ffee00-0000-4000-8000-00000000ba53}"
                     description="fmi3DoStep (or fmi3GetFloat64, fmi3SetFloat64) calls exit(0), abort(), writes through a null pointer, spins or refuses from t = misbehave_time on">
  <CoSimulation modelIdentifier="Hostile3" canHandleVariableCommunicationStepSize="true"/>
  <UnitDefinitions>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <DefaultExperiment startTime="0" stopTime="2" stepSize="0.01"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Float64 name="misbehave_time" valueReference="1" causality="parameter" variability="fixed" start="0.5" unit="s"/>
    <Float64 name="y" valueReference="2" causality="output" unit="s"/>
    <Int32 name="mode" valueReference="3" causality="parameter" variability="fixed" start="0"
           description="0 behave, 1 exit(0), 2 abort(), 3 write through a null pointer, 4 spin forever, 5 sleep 0.1 s each call, 6 refuse (fmi3Error)"/>
    <Int32 name="misbehave_in" valueReference="4" causality="parameter" variability="fixed" start="0" min="0" max="2"
           description="the call that misbehaves: 0 fmi3DoStep, 1 fmi3GetFloat64, 2 fmi3SetFloat64"/>
    <Float64 name="u" valueReference="5" causality="input" start="0"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="2" dependencies="5"/>
    <InitialUnknown valueReference="2"/>
  </ModelStructure>
</fmiModelDescription>
