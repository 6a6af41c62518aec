<edgedata>
    <!-- randomTrips origin weights: traffic enters on the A10 (both directions) and, less, on the primary road -->
    <interval begin="0" end="3600">
        <edge id="264306385" value="3"/>
        <edge id="240042212" value="3"/>
        <edge id="360414561" value="1"/>
    </interval>
</edgedata>
