<?xml version="1.0" encoding="UTF-8"?>

<!-- generated on 2026-12-15 20:13:40.536619 by Eclipse SUMO randomTrips.py v1.28.0
<configuration>
    <net-file value="a10kw_exit.net.xml"/>
    <additional-files value="vtypes.add.xml"/>
    <weights-prefix value="motorway"/>
    <output-trip-file value="trucks.rou.xml"/>
    <prefix value="truck"/>
    <trip-attributes value="type=&quot;truck&quot; departLane=&quot;best&quot; departSpeed=&quot;max&quot;"/>
    <edge-permission value="truck"/>
    <seed value="43"/>
    <min-distance value="300.0"/>
    <end value="600.0"/>
    <period value="12.0"/>
</configuration>
-->

<routes xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/routes_file.xsd">
    <trip id="truck0" depart="0.00" from="240042212" to="240042192#0" type="truck" departLane="best" departSpeed="max"/>
    <trip id="truck1" depart="12.00" from="264306385" to="24498409" type="truck" departLane="best" departSpeed="max"/>
    <trip id="truck2" depart="24.00" from="240042212" to="225981818#1" type="truck" departLane="best" departSpeed="max"/>
    <trip id="truck3" depart="36.00" from="240042212" to="-26842749" type="truck" departLane="best" departSpeed="max"/>
    <trip id="truck4" depart="48.00" from="264306385" to="24498409" type="truck" departLane="best" departSpeed="max"/>
    <trip id="truck5" depart="60.00" from="264306385" to="256366926#1" type="truck" departLane="best" departSpeed="max"/>
    <trip id="truck6" depart="72.00" from="264306385" to="256366925" type="truck" departLane="best" departSpeed="max"/>
    <trip id="truck7" depart="84.00" from="240042212" to="403940535" type="truck" departLane="best" departSpeed="max"/>
    <trip id="truck8" depart="96.00" from="264306385" to="151495015" type="truck" departLane="best" departSpeed="max"/>
    <trip id="truck9" depart="108.00" from="360414561" to="253109038" type="truck" departLane="best" departSpeed="max"/>
    <trip id="truck10" depart="120.00" from="264306385" to="399250313" type="truck" departLane="best" departSpeed="max"/>
    <trip id="truck11" depart="132.00" from="264306385" to="-26842749" type="truck" departLane="best" departSpeed="max"/>
    <trip id="truck12" depart="144.00" from="264306385" to="26842749" type="truck" departLane="best" departSpeed="max"/>
    <trip id="truck13" depart="156.00" from="264306385" to="-256366919" type="truck" departLane="best" departSpeed="max"/>
    <trip id="truck14" depart="168.00" from="264306385" to="151495034" type="truck" departLane="best" departSpeed="max"/>
    <trip id="truck15" depart="180.00" from="360414561" to="256366921#0" type="truck" departLane="best" departSpeed="max"/>
    <trip id="truck16" depart="192.00" from="264306385" to="4054057" type="truck" departLane="best" departSpeed="max"/>
    <trip id="truck17" depart="204.00" from="264306385" to="-256366919" type="truck" departLane="best" departSpeed="max"/>
    <trip id="truck18" depart="216.00" from="360414561" to="256366926#1" type="truck" departLane="best" departSpeed="max"/>
    <trip id="truck19" depart="228.00" from="240042212" to="256366918" type="truck" departLane="best" departSpeed="max"/>
    <trip id="truck20" depart="240.00" from="264306385" to="-24498410#1" type="truck" departLane="best" departSpeed="max"/>
    <trip id="truck21" depart="252.00" from="240042212" to="308396220" type="truck" departLane="best" departSpeed="max"/>
    <trip id="truck22" depart="264.00" from="264306385" to="8008671" type="truck" departLane="best" departSpeed="max"/>
    <trip id="truck23" depart="276.00" from="360414561" to="308396219" type="truck" departLane="best" departSpeed="max"/>
    <trip id="truck24" depart="288.00" from="264306385" to="403940535" type="truck" departLane="best" departSpeed="max"/>
    <trip id="truck25" depart="300.00" from="264306385" to="-26842749" type="truck" departLane="best" departSpeed="max"/>
    <trip id="truck26" depart="312.00" from="240042212" to="403940535" type="truck" departLane="best" departSpeed="max"/>
    <trip id="truck27" depart="324.00" from="264306385" to="-436150918" type="truck" departLane="best" departSpeed="max"/>
    <trip id="truck28" depart="336.00" from="264306385" to="38234312" type="truck" departLane="best" departSpeed="max"/>
    <trip id="truck29" depart="348.00" from="240042212" to="151495020" type="truck" departLane="best" departSpeed="max"/>
    <trip id="truck30" depart="360.00" from="264306385" to="26842749" type="truck" departLane="best" departSpeed="max"/>
    <trip id="truck31" depart="372.00" from="240042212" to="8008671" type="truck" departLane="best" departSpeed="max"/>
    <trip id="truck32" depart="384.00" from="240042212" to="225981818#3" type="truck" departLane="best" departSpeed="max"/>
    <trip id="truck33" depart="396.00" from="264306385" to="256366927" type="truck" departLane="best" departSpeed="max"/>
    <trip id="truck34" depart="408.00" from="264306385" to="38234312" type="truck" departLane="best" departSpeed="max"/>
    <trip id="truck35" depart="420.00" from="360414561" to="4054057" type="truck" departLane="best" departSpeed="max"/>
    <trip id="truck36" depart="432.00" from="264306385" to="-8008670#1" type="truck" departLane="best" departSpeed="max"/>
    <trip id="truck37" depart="444.00" from="240042212" to="-164719876" type="truck" departLane="best" departSpeed="max"/>
    <trip id="truck38" depart="456.00" from="240042212" to="-164719877" type="truck" departLane="best" departSpeed="max"/>
    <trip id="truck39" depart="468.00" from="240042212" to="151495017" type="truck" departLane="best" departSpeed="max"/>
    <trip id="truck40" depart="480.00" from="264306385" to="264308383" type="truck" departLane="best" departSpeed="max"/>
    <trip id="truck41" depart="492.00" from="240042212" to="26842749" type="truck" departLane="best" departSpeed="max"/>
    <trip id="truck42" depart="504.00" from="240042212" to="264308374" type="truck" departLane="best" departSpeed="max"/>
    <trip id="truck43" depart="516.00" from="240042212" to="26842749" type="truck" departLane="best" departSpeed="max"/>
    <trip id="truck44" depart="528.00" from="264306385" to="-8008671" type="truck" departLane="best" departSpeed="max"/>
    <trip id="truck45" depart="540.00" from="264306385" to="151495015" type="truck" departLane="best" departSpeed="max"/>
    <trip id="truck46" depart="552.00" from="264306385" to="225981818#2" type="truck" departLane="best" departSpeed="max"/>
    <trip id="truck47" depart="564.00" from="264306385" to="256366925" type="truck" departLane="best" departSpeed="max"/>
    <trip id="truck48" depart="576.00" from="240042212" to="399250313" type="truck" departLane="best" departSpeed="max"/>
    <trip id="truck49" depart="588.00" from="264306385" to="-164719877" type="truck" departLane="best" departSpeed="max"/>
</routes>
