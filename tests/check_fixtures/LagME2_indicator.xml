<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="LagME2" guid="{5d2f1a63-9e2c-4f63-8b54-1d1ffee2b013}"
                     description="first-order lag x' = (u - x) / T, y = x + k u, as Model Exchange, with an event indicator x - 0.75; a fixture"
                     variableNamingConvention="flat" numberOfEventIndicators="1">
  <ModelExchange modelIdentifier="LagME2"/>
  <UnitDefinitions>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <DefaultExperiment startTime="0" stopTime="2" stepSize="0.01"/>
  <ModelVariables>
    <ScalarVariable name="k" valueReference="0" causality="parameter" variability="fixed">
      <Real start="2"/>
    </ScalarVariable>
    <ScalarVariable name="u" valueReference="1" causality="input" variability="continuous">
      <Real start="1"/>
    </ScalarVariable>
    <ScalarVariable name="x" valueReference="2" causality="output" variability="continuous" initial="calculated">
      <Real/>
    </ScalarVariable>
    <ScalarVariable name="y" valueReference="3" causality="output" variability="continuous" initial="calculated">
      <Real/>
    </ScalarVariable>
    <ScalarVariable name="x0" valueReference="4" causality="parameter" variability="fixed">
      <Real start="0.5"/>
    </ScalarVariable>
    <ScalarVariable name="T" valueReference="5" causality="parameter" variability="fixed">
      <Real start="0.3" unit="s" min="0.001"/>
    </ScalarVariable>
    <ScalarVariable name="der(x)" valueReference="6" causality="local" variability="continuous" initial="calculated">
      <Real derivative="3"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="3" dependencies=""/>
      <Unknown index="4" dependencies="2 3"/>
    </Outputs>
    <Derivatives>
      <Unknown index="7" dependencies="2 3"/>
    </Derivatives>
    <InitialUnknowns>
      <Unknown index="3" dependencies="5"/>
      <Unknown index="4" dependencies="1 2 5"/>
      <Unknown index="7" dependencies="2 5 6"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
