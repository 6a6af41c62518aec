<additional>
    <!-- the demand's vehicle types: cars with SUMO's default Krauss parameters, and trucks -->
    <vType id="car" vClass="passenger" length="4.5" maxSpeed="44" speedFactor="normc(1.0,0.1,0.7,1.3)"/>
    <vType id="truck" vClass="truck" length="16.5" maxSpeed="25" accel="0.8" decel="4.0" speedFactor="normc(0.9,0.05,0.8,1.0)" guiShape="truck/semitrailer" color="0,110,200"/>
</additional>
