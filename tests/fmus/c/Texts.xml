<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Texts" guid="{3f1d6a52-7c0e-4b8e-9d2a-texts0000001}"
                     description="String variables: text = prefix n (t in periods), echo = text_in"
                     variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="Texts" canHandleVariableCommunicationStepSize="true"
                canGetAndSetFMUstate="true"/>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.1"/>
  <ModelVariables>
    <ScalarVariable name="prefix" valueReference="0" causality="parameter" variability="fixed" initial="exact">
      <String start="tick "/>
    </ScalarVariable>
    <ScalarVariable name="text" valueReference="1" causality="output" variability="discrete" initial="calculated">
      <String/>
    </ScalarVariable>
    <ScalarVariable name="period" valueReference="2" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.1"/>
    </ScalarVariable>
    <ScalarVariable name="text_in" valueReference="3" causality="input" variability="discrete">
      <String start=""/>
    </ScalarVariable>
    <ScalarVariable name="echo" valueReference="4" causality="output" variability="discrete" initial="calculated">
      <String/>
    </ScalarVariable>
    <ScalarVariable name="length" valueReference="5" causality="output" variability="discrete" initial="calculated">
      <Integer/>
    </ScalarVariable>
    <ScalarVariable name="bad_from" valueReference="6" causality="parameter" variability="fixed" initial="exact">
      <Real start="1e300"/>
    </ScalarVariable>
    <ScalarVariable name="bad_kind" valueReference="7" causality="parameter" variability="fixed" initial="exact">
      <Integer start="1"/>
    </ScalarVariable>
    <ScalarVariable name="log_terminate" valueReference="8" causality="parameter" variability="fixed" initial="exact">
      <Boolean start="false"/>
    </ScalarVariable>
    <ScalarVariable name="terminate_at" valueReference="9" causality="parameter" variability="fixed" initial="exact">
      <Real start="1e300"/>
    </ScalarVariable>
    <ScalarVariable name="explain" valueReference="10" causality="parameter" variability="fixed" initial="exact">
      <Boolean start="false"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="2" dependencies=""/>
      <Unknown index="5" dependencies="4"/>
      <Unknown index="6" dependencies="4"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="2" dependencies=""/>
      <Unknown index="5" dependencies="4"/>
      <Unknown index="6" dependencies="4"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
