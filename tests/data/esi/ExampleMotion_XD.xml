<?xml version="1.0" encoding="UTF-8"?>
<!-- plugwork test data: an ESI file written as vendors publish them (ETG.2000): one vendor,
     two servo drive types, one of them in two revisions (the first with a fixed position-mode
     mapping, the second assignable); the second type's file gives no rated torque. -->
<EtherCATInfo xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" Version="1.6" xsi:noNamespaceSchemaLocation="EtherCATInfo.xsd">
  <Vendor>
    <Id>#x00000A5D</Id>
    <Name LcId="1033">Example Motion</Name>
  </Vendor>
  <Descriptions>
    <Groups>
      <Group>
        <Type>ServoDrives</Type>
        <Name LcId="1033">Servo Drives</Name>
      </Group>
    </Groups>
    <Devices>
      <Device Physics="YY">
        <Type ProductCode="#x00000140" RevisionNo="#x00010000">XD1-40</Type>
        <Name LcId="1033"><![CDATA[XD1-40 servo drive (rev 1)]]></Name>
        <GroupType>ServoDrives</GroupType>
        <Profile>
          <ProfileNo>402</ProfileNo>
          <AddInfo>2</AddInfo>
          <Dictionary>
            <DataTypes>
            <DataType><Name>UINT</Name><BitSize>16</BitSize></DataType>
            <DataType><Name>UDINT</Name><BitSize>32</BitSize></DataType>
            <DataType>
              <Name>DT1018</Name><BitSize>144</BitSize>
              <SubItem><SubIdx>0</SubIdx><Name>SubIndex 000</Name><Type>USINT</Type><BitSize>8</BitSize><BitOffs>0</BitOffs><Flags><Access>ro</Access></Flags></SubItem>
              <SubItem><SubIdx>1</SubIdx><Name>Vendor ID</Name><Type>UDINT</Type><BitSize>32</BitSize><BitOffs>16</BitOffs><Flags><Access>ro</Access></Flags></SubItem>
            </DataType>
            <DataType>
              <Name>DT608F</Name><BitSize>80</BitSize>
              <SubItem><SubIdx>0</SubIdx><Name>SubIndex 000</Name><Type>USINT</Type><BitSize>8</BitSize><BitOffs>0</BitOffs><Flags><Access>ro</Access></Flags></SubItem>
              <SubItem><SubIdx>1</SubIdx><Name>Encoder increments</Name><Type>UDINT</Type><BitSize>32</BitSize><BitOffs>16</BitOffs><Flags><Access>rw</Access></Flags></SubItem>
              <SubItem><SubIdx>2</SubIdx><Name>Motor revolutions</Name><Type>UDINT</Type><BitSize>32</BitSize><BitOffs>48</BitOffs><Flags><Access>rw</Access></Flags></SubItem>
            </DataType>
            <DataType>
              <Name>DT6091</Name><BitSize>80</BitSize>
              <SubItem><SubIdx>0</SubIdx><Name>SubIndex 000</Name><Type>USINT</Type><BitSize>8</BitSize><BitOffs>0</BitOffs><Flags><Access>ro</Access></Flags></SubItem>
              <SubItem><SubIdx>1</SubIdx><Name>Motor revolutions</Name><Type>UDINT</Type><BitSize>32</BitSize><BitOffs>16</BitOffs><Flags><Access>rw</Access></Flags></SubItem>
              <SubItem><SubIdx>2</SubIdx><Name>Shaft revolutions</Name><Type>UDINT</Type><BitSize>32</BitSize><BitOffs>48</BitOffs><Flags><Access>rw</Access></Flags></SubItem>
            </DataType>
            </DataTypes>
            <Objects>
            <Object>
              <Index>#x1000</Index>
              <Name>Device type</Name>
              <Type>UDINT</Type>
              <BitSize>32</BitSize>
              <Info><DefaultData>92010200</DefaultData></Info>
              <Flags><Access>ro</Access></Flags>
            </Object>
            <Object>
              <Index>#x1018</Index>
              <Name>Identity</Name>
              <Type>DT1018</Type>
              <BitSize>144</BitSize>
              <Info><SubItem><Name>Vendor ID</Name><Info><DefaultData>5D0A0000</DefaultData></Info></SubItem></Info>
              <Flags><Access>rw</Access></Flags>
            </Object>
            <Object>
              <Index>#x603F</Index>
              <Name>Error code</Name>
              <Type>UINT</Type>
              <BitSize>16</BitSize>
              
              <Flags><Access>ro</Access><PdoMapping>T</PdoMapping></Flags>
            </Object>
            <Object>
              <Index>#x6040</Index>
              <Name>Controlword</Name>
              <Type>UINT</Type>
              <BitSize>16</BitSize>
              
              <Flags><Access>rw</Access><PdoMapping>R</PdoMapping></Flags>
            </Object>
            <Object>
              <Index>#x6041</Index>
              <Name>Statusword</Name>
              <Type>UINT</Type>
              <BitSize>16</BitSize>
              
              <Flags><Access>ro</Access><PdoMapping>T</PdoMapping></Flags>
            </Object>
            <Object>
              <Index>#x6060</Index>
              <Name>Modes of operation</Name>
              <Type>SINT</Type>
              <BitSize>8</BitSize>
              <Info><DefaultData>08</DefaultData></Info>
              <Flags><Access>rw</Access><PdoMapping>R</PdoMapping></Flags>
            </Object>
            <Object>
              <Index>#x6061</Index>
              <Name>Modes of operation display</Name>
              <Type>SINT</Type>
              <BitSize>8</BitSize>
              
              <Flags><Access>ro</Access><PdoMapping>T</PdoMapping></Flags>
            </Object>
            <Object>
              <Index>#x6064</Index>
              <Name>Position actual value</Name>
              <Type>DINT</Type>
              <BitSize>32</BitSize>
              
              <Flags><Access>ro</Access><PdoMapping>T</PdoMapping></Flags>
            </Object>
            <Object>
              <Index>#x606C</Index>
              <Name>Velocity actual value</Name>
              <Type>DINT</Type>
              <BitSize>32</BitSize>
              
              <Flags><Access>ro</Access><PdoMapping>T</PdoMapping></Flags>
            </Object>
            <Object>
              <Index>#x6071</Index>
              <Name>Target torque</Name>
              <Type>INT</Type>
              <BitSize>16</BitSize>
              
              <Flags><Access>rw</Access><PdoMapping>R</PdoMapping></Flags>
            </Object>
            <Object>
              <Index>#x6077</Index>
              <Name>Torque actual value</Name>
              <Type>INT</Type>
              <BitSize>16</BitSize>
              
              <Flags><Access>ro</Access><PdoMapping>T</PdoMapping></Flags>
            </Object>
            <Object>
              <Index>#x607A</Index>
              <Name>Target position</Name>
              <Type>DINT</Type>
              <BitSize>32</BitSize>
              
              <Flags><Access>rw</Access><PdoMapping>R</PdoMapping></Flags>
            </Object>
            <Object>
              <Index>#x608F</Index>
              <Name>Position encoder resolution</Name>
              <Type>DT608F</Type>
              <BitSize>80</BitSize>
              <Info><SubItem><Name>Encoder increments</Name><Info><DefaultData>00000200</DefaultData></Info></SubItem><SubItem><Name>Motor revolutions</Name><Info><DefaultData>01000000</DefaultData></Info></SubItem></Info>
              <Flags><Access>rw</Access></Flags>
            </Object>
            <Object>
              <Index>#x6091</Index>
              <Name>Gear ratio</Name>
              <Type>DT6091</Type>
              <BitSize>80</BitSize>
              <Info><SubItem><Name>Motor revolutions</Name><Info><DefaultData>64000000</DefaultData></Info></SubItem><SubItem><Name>Shaft revolutions</Name><Info><DefaultData>01000000</DefaultData></Info></SubItem></Info>
              <Flags><Access>rw</Access></Flags>
            </Object>
            <Object>
              <Index>#x6076</Index>
              <Name>Motor rated torque</Name>
              <Type>UDINT</Type>
              <BitSize>32</BitSize>
              <Info><DefaultData>2C010000</DefaultData></Info>
              <Flags><Access>rw</Access></Flags>
            </Object>
            </Objects>
          </Dictionary>
        </Profile>
        <Fmmu>Outputs</Fmmu>
        <Fmmu>Inputs</Fmmu>
        <Fmmu>MBoxState</Fmmu>
        <Sm MinSize="34" MaxSize="128" DefaultSize="128" StartAddress="#x1000" ControlByte="#x26" Enable="1">MBoxOut</Sm>
        <Sm MinSize="34" MaxSize="128" DefaultSize="128" StartAddress="#x1080" ControlByte="#x22" Enable="1">MBoxIn</Sm>
        <Sm StartAddress="#x1100" ControlByte="#x64" Enable="1">Outputs</Sm>
        <Sm StartAddress="#x1400" ControlByte="#x20" Enable="1">Inputs</Sm>
        <RxPdo Fixed="1" Sm="2">
          <Index>#x1600</Index>
          <Name>Outputs (CSP)</Name>
          <Entry><Index>#x6040</Index><SubIndex>0</SubIndex><BitLen>16</BitLen><Name>Controlword</Name><DataType>UINT</DataType></Entry>
          <Entry><Index>#x607A</Index><SubIndex>0</SubIndex><BitLen>32</BitLen><Name>Target position</Name><DataType>DINT</DataType></Entry>
        </RxPdo>
        <TxPdo Fixed="1" Sm="3">
          <Index>#x1A00</Index>
          <Name>Inputs</Name>
          <Entry><Index>#x6041</Index><SubIndex>0</SubIndex><BitLen>16</BitLen><Name>Statusword</Name><DataType>UINT</DataType></Entry>
          <Entry><Index>#x6061</Index><SubIndex>0</SubIndex><BitLen>8</BitLen><Name>Modes of operation display</Name><DataType>SINT</DataType></Entry>
          <Entry><Index>#x6064</Index><SubIndex>0</SubIndex><BitLen>32</BitLen><Name>Position actual value</Name><DataType>DINT</DataType></Entry>
          <Entry><Index>#x606C</Index><SubIndex>0</SubIndex><BitLen>32</BitLen><Name>Velocity actual value</Name><DataType>DINT</DataType></Entry>
          <Entry><Index>#x6077</Index><SubIndex>0</SubIndex><BitLen>16</BitLen><Name>Torque actual value</Name><DataType>INT</DataType></Entry>
          <Entry><Index>#x603F</Index><SubIndex>0</SubIndex><BitLen>16</BitLen><Name>Error code</Name><DataType>UINT</DataType></Entry>
        </TxPdo>
        <Mailbox DataLinkLayer="true">
          <CoE SdoInfo="true" PdoAssign="false" PdoConfig="false" CompleteAccess="false"/>
        </Mailbox>
        <Dc>
          <OpMode><Name>DC</Name><Desc>DC-Synchron</Desc><AssignActivate>#x0300</AssignActivate><CycleTimeSync0 Factor="1">0</CycleTimeSync0><ShiftTimeSync0>0</ShiftTimeSync0></OpMode>
          <OpMode><Name>FreeRun</Name><Desc>FreeRun</Desc><AssignActivate>#x0000</AssignActivate></OpMode>
        </Dc>
        <Eeprom><ByteSize>2048</ByteSize><ConfigData>0C0E00880000</ConfigData></Eeprom>
      </Device>
      <Device Physics="YY">
        <Type ProductCode="#x00000140" RevisionNo="#x00020000">XD1-40</Type>
        <Name LcId="1033"><![CDATA[XD1-40 servo drive]]></Name>
        <GroupType>ServoDrives</GroupType>
        <Profile>
          <ProfileNo>402</ProfileNo>
          <AddInfo>2</AddInfo>
          <Dictionary>
            <DataTypes>
            <DataType><Name>UINT</Name><BitSize>16</BitSize></DataType>
            <DataType><Name>UDINT</Name><BitSize>32</BitSize></DataType>
            <DataType>
              <Name>DT1018</Name><BitSize>144</BitSize>
              <SubItem><SubIdx>0</SubIdx><Name>SubIndex 000</Name><Type>USINT</Type><BitSize>8</BitSize><BitOffs>0</BitOffs><Flags><Access>ro</Access></Flags></SubItem>
              <SubItem><SubIdx>1</SubIdx><Name>Vendor ID</Name><Type>UDINT</Type><BitSize>32</BitSize><BitOffs>16</BitOffs><Flags><Access>ro</Access></Flags></SubItem>
            </DataType>
            <DataType>
              <Name>DT608F</Name><BitSize>80</BitSize>
              <SubItem><SubIdx>0</SubIdx><Name>SubIndex 000</Name><Type>USINT</Type><BitSize>8</BitSize><BitOffs>0</BitOffs><Flags><Access>ro</Access></Flags></SubItem>
              <SubItem><SubIdx>1</SubIdx><Name>Encoder increments</Name><Type>UDINT</Type><BitSize>32</BitSize><BitOffs>16</BitOffs><Flags><Access>rw</Access></Flags></SubItem>
              <SubItem><SubIdx>2</SubIdx><Name>Motor revolutions</Name><Type>UDINT</Type><BitSize>32</BitSize><BitOffs>48</BitOffs><Flags><Access>rw</Access></Flags></SubItem>
            </DataType>
            <DataType>
              <Name>DT6091</Name><BitSize>80</BitSize>
              <SubItem><SubIdx>0</SubIdx><Name>SubIndex 000</Name><Type>USINT</Type><BitSize>8</BitSize><BitOffs>0</BitOffs><Flags><Access>ro</Access></Flags></SubItem>
              <SubItem><SubIdx>1</SubIdx><Name>Motor revolutions</Name><Type>UDINT</Type><BitSize>32</BitSize><BitOffs>16</BitOffs><Flags><Access>rw</Access></Flags></SubItem>
              <SubItem><SubIdx>2</SubIdx><Name>Shaft revolutions</Name><Type>UDINT</Type><BitSize>32</BitSize><BitOffs>48</BitOffs><Flags><Access>rw</Access></Flags></SubItem>
            </DataType>
            </DataTypes>
            <Objects>
            <Object>
              <Index>#x1000</Index>
              <Name>Device type</Name>
              <Type>UDINT</Type>
              <BitSize>32</BitSize>
              <Info><DefaultData>92010200</DefaultData></Info>
              <Flags><Access>ro</Access></Flags>
            </Object>
            <Object>
              <Index>#x1018</Index>
              <Name>Identity</Name>
              <Type>DT1018</Type>
              <BitSize>144</BitSize>
              <Info><SubItem><Name>Vendor ID</Name><Info><DefaultData>5D0A0000</DefaultData></Info></SubItem></Info>
              <Flags><Access>rw</Access></Flags>
            </Object>
            <Object>
              <Index>#x603F</Index>
              <Name>Error code</Name>
              <Type>UINT</Type>
              <BitSize>16</BitSize>
              
              <Flags><Access>ro</Access><PdoMapping>T</PdoMapping></Flags>
            </Object>
            <Object>
              <Index>#x6040</Index>
              <Name>Controlword</Name>
              <Type>UINT</Type>
              <BitSize>16</BitSize>
              
              <Flags><Access>rw</Access><PdoMapping>R</PdoMapping></Flags>
            </Object>
            <Object>
              <Index>#x6041</Index>
              <Name>Statusword</Name>
              <Type>UINT</Type>
              <BitSize>16</BitSize>
              
              <Flags><Access>ro</Access><PdoMapping>T</PdoMapping></Flags>
            </Object>
            <Object>
              <Index>#x6060</Index>
              <Name>Modes of operation</Name>
              <Type>SINT</Type>
              <BitSize>8</BitSize>
              <Info><DefaultData>08</DefaultData></Info>
              <Flags><Access>rw</Access><PdoMapping>R</PdoMapping></Flags>
            </Object>
            <Object>
              <Index>#x6061</Index>
              <Name>Modes of operation display</Name>
              <Type>SINT</Type>
              <BitSize>8</BitSize>
              
              <Flags><Access>ro</Access><PdoMapping>T</PdoMapping></Flags>
            </Object>
            <Object>
              <Index>#x6064</Index>
              <Name>Position actual value</Name>
              <Type>DINT</Type>
              <BitSize>32</BitSize>
              
              <Flags><Access>ro</Access><PdoMapping>T</PdoMapping></Flags>
            </Object>
            <Object>
              <Index>#x606C</Index>
              <Name>Velocity actual value</Name>
              <Type>DINT</Type>
              <BitSize>32</BitSize>
              
              <Flags><Access>ro</Access><PdoMapping>T</PdoMapping></Flags>
            </Object>
            <Object>
              <Index>#x6071</Index>
              <Name>Target torque</Name>
              <Type>INT</Type>
              <BitSize>16</BitSize>
              
              <Flags><Access>rw</Access><PdoMapping>R</PdoMapping></Flags>
            </Object>
            <Object>
              <Index>#x6077</Index>
              <Name>Torque actual value</Name>
              <Type>INT</Type>
              <BitSize>16</BitSize>
              
              <Flags><Access>ro</Access><PdoMapping>T</PdoMapping></Flags>
            </Object>
            <Object>
              <Index>#x607A</Index>
              <Name>Target position</Name>
              <Type>DINT</Type>
              <BitSize>32</BitSize>
              
              <Flags><Access>rw</Access><PdoMapping>R</PdoMapping></Flags>
            </Object>
            <Object>
              <Index>#x608F</Index>
              <Name>Position encoder resolution</Name>
              <Type>DT608F</Type>
              <BitSize>80</BitSize>
              <Info><SubItem><Name>Encoder increments</Name><Info><DefaultData>00000200</DefaultData></Info></SubItem><SubItem><Name>Motor revolutions</Name><Info><DefaultData>01000000</DefaultData></Info></SubItem></Info>
              <Flags><Access>rw</Access></Flags>
            </Object>
            <Object>
              <Index>#x6091</Index>
              <Name>Gear ratio</Name>
              <Type>DT6091</Type>
              <BitSize>80</BitSize>
              <Info><SubItem><Name>Motor revolutions</Name><Info><DefaultData>64000000</DefaultData></Info></SubItem><SubItem><Name>Shaft revolutions</Name><Info><DefaultData>01000000</DefaultData></Info></SubItem></Info>
              <Flags><Access>rw</Access></Flags>
            </Object>
            <Object>
              <Index>#x6076</Index>
              <Name>Motor rated torque</Name>
              <Type>UDINT</Type>
              <BitSize>32</BitSize>
              <Info><DefaultData>2C010000</DefaultData></Info>
              <Flags><Access>rw</Access></Flags>
            </Object>
            </Objects>
          </Dictionary>
        </Profile>
        <Fmmu>Outputs</Fmmu>
        <Fmmu>Inputs</Fmmu>
        <Fmmu>MBoxState</Fmmu>
        <Sm MinSize="34" MaxSize="128" DefaultSize="128" StartAddress="#x1000" ControlByte="#x26" Enable="1">MBoxOut</Sm>
        <Sm MinSize="34" MaxSize="128" DefaultSize="128" StartAddress="#x1080" ControlByte="#x22" Enable="1">MBoxIn</Sm>
        <Sm StartAddress="#x1100" ControlByte="#x64" Enable="1">Outputs</Sm>
        <Sm StartAddress="#x1400" ControlByte="#x20" Enable="1">Inputs</Sm>
        <RxPdo Sm="2">
          <Index>#x1600</Index>
          <Name>Outputs</Name>
          <Entry><Index>#x6040</Index><SubIndex>0</SubIndex><BitLen>16</BitLen><Name>Controlword</Name><DataType>UINT</DataType></Entry>
          <Entry><Index>#x6060</Index><SubIndex>0</SubIndex><BitLen>8</BitLen><Name>Modes of operation</Name><DataType>SINT</DataType></Entry>
          <Entry><Index>#x6071</Index><SubIndex>0</SubIndex><BitLen>16</BitLen><Name>Target torque</Name><DataType>INT</DataType></Entry>
        </RxPdo>
        <RxPdo>
          <Index>#x1601</Index>
          <Name>Outputs (CST)</Name>
          <Entry><Index>#x6040</Index><SubIndex>0</SubIndex><BitLen>16</BitLen><Name>Controlword</Name><DataType>UINT</DataType></Entry>
          <Entry><Index>#x6060</Index><SubIndex>0</SubIndex><BitLen>8</BitLen><Name>Modes of operation</Name><DataType>SINT</DataType></Entry>
          <Entry><Index>#x6071</Index><SubIndex>0</SubIndex><BitLen>16</BitLen><Name>Target torque</Name><DataType>INT</DataType></Entry>
        </RxPdo>
        <TxPdo Sm="3">
          <Index>#x1A00</Index>
          <Name>Inputs</Name>
          <Entry><Index>#x6041</Index><SubIndex>0</SubIndex><BitLen>16</BitLen><Name>Statusword</Name><DataType>UINT</DataType></Entry>
          <Entry><Index>#x6061</Index><SubIndex>0</SubIndex><BitLen>8</BitLen><Name>Modes of operation display</Name><DataType>SINT</DataType></Entry>
          <Entry><Index>#x6064</Index><SubIndex>0</SubIndex><BitLen>32</BitLen><Name>Position actual value</Name><DataType>DINT</DataType></Entry>
          <Entry><Index>#x606C</Index><SubIndex>0</SubIndex><BitLen>32</BitLen><Name>Velocity actual value</Name><DataType>DINT</DataType></Entry>
          <Entry><Index>#x6077</Index><SubIndex>0</SubIndex><BitLen>16</BitLen><Name>Torque actual value</Name><DataType>INT</DataType></Entry>
          <Entry><Index>#x603F</Index><SubIndex>0</SubIndex><BitLen>16</BitLen><Name>Error code</Name><DataType>UINT</DataType></Entry>
        </TxPdo>
        <Mailbox DataLinkLayer="true">
          <CoE SdoInfo="true" PdoAssign="true" PdoConfig="true" CompleteAccess="false"/>
        </Mailbox>
        <Dc>
          <OpMode><Name>DC</Name><Desc>DC-Synchron</Desc><AssignActivate>#x0300</AssignActivate><CycleTimeSync0 Factor="1">0</CycleTimeSync0><ShiftTimeSync0>0</ShiftTimeSync0></OpMode>
          <OpMode><Name>FreeRun</Name><Desc>FreeRun</Desc><AssignActivate>#x0000</AssignActivate></OpMode>
        </Dc>
        <Eeprom><ByteSize>2048</ByteSize><ConfigData>0C0E00880000</ConfigData></Eeprom>
      </Device>
      <Device Physics="YY">
        <Type ProductCode="#x00000280" RevisionNo="#x00010000">XD2-80</Type>
        <Name LcId="1033"><![CDATA[XD2-80 servo drive]]></Name>
        <GroupType>ServoDrives</GroupType>
        <Profile>
          <ProfileNo>402</ProfileNo>
          <AddInfo>2</AddInfo>
          <Dictionary>
            <DataTypes>
            <DataType><Name>UINT</Name><BitSize>16</BitSize></DataType>
            <DataType><Name>UDINT</Name><BitSize>32</BitSize></DataType>
            <DataType>
              <Name>DT1018</Name><BitSize>144</BitSize>
              <SubItem><SubIdx>0</SubIdx><Name>SubIndex 000</Name><Type>USINT</Type><BitSize>8</BitSize><BitOffs>0</BitOffs><Flags><Access>ro</Access></Flags></SubItem>
              <SubItem><SubIdx>1</SubIdx><Name>Vendor ID</Name><Type>UDINT</Type><BitSize>32</BitSize><BitOffs>16</BitOffs><Flags><Access>ro</Access></Flags></SubItem>
            </DataType>
            <DataType>
              <Name>DT608F</Name><BitSize>80</BitSize>
              <SubItem><SubIdx>0</SubIdx><Name>SubIndex 000</Name><Type>USINT</Type><BitSize>8</BitSize><BitOffs>0</BitOffs><Flags><Access>ro</Access></Flags></SubItem>
              <SubItem><SubIdx>1</SubIdx><Name>Encoder increments</Name><Type>UDINT</Type><BitSize>32</BitSize><BitOffs>16</BitOffs><Flags><Access>rw</Access></Flags></SubItem>
              <SubItem><SubIdx>2</SubIdx><Name>Motor revolutions</Name><Type>UDINT</Type><BitSize>32</BitSize><BitOffs>48</BitOffs><Flags><Access>rw</Access></Flags></SubItem>
            </DataType>
            <DataType>
              <Name>DT6091</Name><BitSize>80</BitSize>
              <SubItem><SubIdx>0</SubIdx><Name>SubIndex 000</Name><Type>USINT</Type><BitSize>8</BitSize><BitOffs>0</BitOffs><Flags><Access>ro</Access></Flags></SubItem>
              <SubItem><SubIdx>1</SubIdx><Name>Motor revolutions</Name><Type>UDINT</Type><BitSize>32</BitSize><BitOffs>16</BitOffs><Flags><Access>rw</Access></Flags></SubItem>
              <SubItem><SubIdx>2</SubIdx><Name>Shaft revolutions</Name><Type>UDINT</Type><BitSize>32</BitSize><BitOffs>48</BitOffs><Flags><Access>rw</Access></Flags></SubItem>
            </DataType>
            </DataTypes>
            <Objects>
            <Object>
              <Index>#x1000</Index>
              <Name>Device type</Name>
              <Type>UDINT</Type>
              <BitSize>32</BitSize>
              <Info><DefaultData>92010200</DefaultData></Info>
              <Flags><Access>ro</Access></Flags>
            </Object>
            <Object>
              <Index>#x1018</Index>
              <Name>Identity</Name>
              <Type>DT1018</Type>
              <BitSize>144</BitSize>
              <Info><SubItem><Name>Vendor ID</Name><Info><DefaultData>5D0A0000</DefaultData></Info></SubItem></Info>
              <Flags><Access>rw</Access></Flags>
            </Object>
            <Object>
              <Index>#x603F</Index>
              <Name>Error code</Name>
              <Type>UINT</Type>
              <BitSize>16</BitSize>
              
              <Flags><Access>ro</Access><PdoMapping>T</PdoMapping></Flags>
            </Object>
            <Object>
              <Index>#x6040</Index>
              <Name>Controlword</Name>
              <Type>UINT</Type>
              <BitSize>16</BitSize>
              
              <Flags><Access>rw</Access><PdoMapping>R</PdoMapping></Flags>
            </Object>
            <Object>
              <Index>#x6041</Index>
              <Name>Statusword</Name>
              <Type>UINT</Type>
              <BitSize>16</BitSize>
              
              <Flags><Access>ro</Access><PdoMapping>T</PdoMapping></Flags>
            </Object>
            <Object>
              <Index>#x6060</Index>
              <Name>Modes of operation</Name>
              <Type>SINT</Type>
              <BitSize>8</BitSize>
              <Info><DefaultData>08</DefaultData></Info>
              <Flags><Access>rw</Access><PdoMapping>R</PdoMapping></Flags>
            </Object>
            <Object>
              <Index>#x6061</Index>
              <Name>Modes of operation display</Name>
              <Type>SINT</Type>
              <BitSize>8</BitSize>
              
              <Flags><Access>ro</Access><PdoMapping>T</PdoMapping></Flags>
            </Object>
            <Object>
              <Index>#x6064</Index>
              <Name>Position actual value</Name>
              <Type>DINT</Type>
              <BitSize>32</BitSize>
              
              <Flags><Access>ro</Access><PdoMapping>T</PdoMapping></Flags>
            </Object>
            <Object>
              <Index>#x606C</Index>
              <Name>Velocity actual value</Name>
              <Type>DINT</Type>
              <BitSize>32</BitSize>
              
              <Flags><Access>ro</Access><PdoMapping>T</PdoMapping></Flags>
            </Object>
            <Object>
              <Index>#x6071</Index>
              <Name>Target torque</Name>
              <Type>INT</Type>
              <BitSize>16</BitSize>
              
              <Flags><Access>rw</Access><PdoMapping>R</PdoMapping></Flags>
            </Object>
            <Object>
              <Index>#x6077</Index>
              <Name>Torque actual value</Name>
              <Type>INT</Type>
              <BitSize>16</BitSize>
              
              <Flags><Access>ro</Access><PdoMapping>T</PdoMapping></Flags>
            </Object>
            <Object>
              <Index>#x607A</Index>
              <Name>Target position</Name>
              <Type>DINT</Type>
              <BitSize>32</BitSize>
              
              <Flags><Access>rw</Access><PdoMapping>R</PdoMapping></Flags>
            </Object>
            <Object>
              <Index>#x608F</Index>
              <Name>Position encoder resolution</Name>
              <Type>DT608F</Type>
              <BitSize>80</BitSize>
              <Info><SubItem><Name>Encoder increments</Name><Info><DefaultData>00000200</DefaultData></Info></SubItem><SubItem><Name>Motor revolutions</Name><Info><DefaultData>01000000</DefaultData></Info></SubItem></Info>
              <Flags><Access>rw</Access></Flags>
            </Object>
            <Object>
              <Index>#x6091</Index>
              <Name>Gear ratio</Name>
              <Type>DT6091</Type>
              <BitSize>80</BitSize>
              <Info><SubItem><Name>Motor revolutions</Name><Info><DefaultData>64000000</DefaultData></Info></SubItem><SubItem><Name>Shaft revolutions</Name><Info><DefaultData>01000000</DefaultData></Info></SubItem></Info>
              <Flags><Access>rw</Access></Flags>
            </Object>
            </Objects>
          </Dictionary>
        </Profile>
        <Fmmu>Outputs</Fmmu>
        <Fmmu>Inputs</Fmmu>
        <Fmmu>MBoxState</Fmmu>
        <Sm MinSize="34" MaxSize="128" DefaultSize="128" StartAddress="#x1000" ControlByte="#x26" Enable="1">MBoxOut</Sm>
        <Sm MinSize="34" MaxSize="128" DefaultSize="128" StartAddress="#x1080" ControlByte="#x22" Enable="1">MBoxIn</Sm>
        <Sm StartAddress="#x1100" ControlByte="#x64" Enable="1">Outputs</Sm>
        <Sm StartAddress="#x1400" ControlByte="#x20" Enable="1">Inputs</Sm>
        <RxPdo Sm="2">
          <Index>#x1600</Index>
          <Name>Outputs</Name>
          <Entry><Index>#x6040</Index><SubIndex>0</SubIndex><BitLen>16</BitLen><Name>Controlword</Name><DataType>UINT</DataType></Entry>
          <Entry><Index>#x6060</Index><SubIndex>0</SubIndex><BitLen>8</BitLen><Name>Modes of operation</Name><DataType>SINT</DataType></Entry>
          <Entry><Index>#x6071</Index><SubIndex>0</SubIndex><BitLen>16</BitLen><Name>Target torque</Name><DataType>INT</DataType></Entry>
        </RxPdo>
        <RxPdo>
          <Index>#x1601</Index>
          <Name>Outputs (CST)</Name>
          <Entry><Index>#x6040</Index><SubIndex>0</SubIndex><BitLen>16</BitLen><Name>Controlword</Name><DataType>UINT</DataType></Entry>
          <Entry><Index>#x6060</Index><SubIndex>0</SubIndex><BitLen>8</BitLen><Name>Modes of operation</Name><DataType>SINT</DataType></Entry>
          <Entry><Index>#x6071</Index><SubIndex>0</SubIndex><BitLen>16</BitLen><Name>Target torque</Name><DataType>INT</DataType></Entry>
        </RxPdo>
        <TxPdo Sm="3">
          <Index>#x1A00</Index>
          <Name>Inputs</Name>
          <Entry><Index>#x6041</Index><SubIndex>0</SubIndex><BitLen>16</BitLen><Name>Statusword</Name><DataType>UINT</DataType></Entry>
          <Entry><Index>#x6061</Index><SubIndex>0</SubIndex><BitLen>8</BitLen><Name>Modes of operation display</Name><DataType>SINT</DataType></Entry>
          <Entry><Index>#x6064</Index><SubIndex>0</SubIndex><BitLen>32</BitLen><Name>Position actual value</Name><DataType>DINT</DataType></Entry>
          <Entry><Index>#x606C</Index><SubIndex>0</SubIndex><BitLen>32</BitLen><Name>Velocity actual value</Name><DataType>DINT</DataType></Entry>
          <Entry><Index>#x6077</Index><SubIndex>0</SubIndex><BitLen>16</BitLen><Name>Torque actual value</Name><DataType>INT</DataType></Entry>
          <Entry><Index>#x603F</Index><SubIndex>0</SubIndex><BitLen>16</BitLen><Name>Error code</Name><DataType>UINT</DataType></Entry>
        </TxPdo>
        <Mailbox DataLinkLayer="true">
          <CoE SdoInfo="true" PdoAssign="true" PdoConfig="true" CompleteAccess="false"/>
        </Mailbox>
        <Dc>
          <OpMode><Name>DC</Name><Desc>DC-Synchron</Desc><AssignActivate>#x0300</AssignActivate><CycleTimeSync0 Factor="1">0</CycleTimeSync0><ShiftTimeSync0>0</ShiftTimeSync0></OpMode>
          <OpMode><Name>FreeRun</Name><Desc>FreeRun</Desc><AssignActivate>#x0000</AssignActivate></OpMode>
        </Dc>
        <Eeprom><ByteSize>2048</ByteSize><ConfigData>0C0E00880000</ConfigData></Eeprom>
      </Device>
    </Devices>
  </Descriptions>
</EtherCATInfo>
