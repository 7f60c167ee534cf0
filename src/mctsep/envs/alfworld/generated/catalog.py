"""What a generated room may contain, distilled from the real ALFWorld games (json_2.1.1).

The numbers below were counted over the 3,893 real ``game.tw-pddl`` files (train, valid_train,
valid_seen), so generated scenes put things where ALFRED put them: pillows on beds and sofas,
pots on stove burners, eggs in the fridge. They are static tables, not read from the data set at
run time, because the main job must run with no data set at all. ``CAN_CONTAIN`` is
``alfworld.gen.constants.VAL_RECEPTACLE_OBJECTS`` restricted to the static receptacles and the
objects used here (a test checks that it stays a faithful copy); importing alfworld itself is
avoided because ``alfworld.info`` writes ``ALFWORLD_DATA`` into the environment on import.
"""

from __future__ import annotations

from dataclasses import dataclass

TASK_TYPES: tuple[str, ...] = (
    "pick_and_place_simple",
    "look_at_obj_in_light",
    "pick_clean_then_place_in_recep",
    "pick_heat_then_place_in_recep",
    "pick_cool_then_place_in_recep",
    "pick_two_obj_and_place",
)

# The paper's names (Table 1 columns) for ALFWorld's task types.
PAPER_NAMES: dict[str, str] = {
    "pick_and_place_simple": "Pick&Place",
    "look_at_obj_in_light": "Look-in-Light",
    "pick_clean_then_place_in_recep": "Clean&Place",
    "pick_heat_then_place_in_recep": "Heat&Place",
    "pick_cool_then_place_in_recep": "Cool&Place",
    "pick_two_obj_and_place": "Pick-2&Place",
}

# The state change each transform task asks for: command verb, affordance, appliance type (the
# domain's CleanObject/HeatObject/CoolObject accept only these receptacle types).
TRANSFORMS: dict[str, tuple[str, str, str]] = {
    "pick_clean_then_place_in_recep": ("clean", "cleanable", "SinkBasin"),
    "pick_heat_then_place_in_recep": ("heat", "heatable", "Microwave"),
    "pick_cool_then_place_in_recep": ("cool", "coolable", "Fridge"),
}

# Room kinds each task type occurs in, with how many real games of the type each kind holds.
TASK_KINDS: dict[str, dict[str, int]] = {
    "pick_and_place_simple": {"kitchen": 92, "living": 231, "bedroom": 257, "bath": 291},
    "look_at_obj_in_light": {"bedroom": 286, "living": 54},
    "pick_clean_then_place_in_recep": {"kitchen": 547, "bath": 167},
    "pick_heat_then_place_in_recep": {"kitchen": 500},
    "pick_cool_then_place_in_recep": {"kitchen": 586},
    "pick_two_obj_and_place": {"kitchen": 129, "living": 237, "bedroom": 260, "bath": 256},
}

# (object, target receptacle) pairs seen at least twice per task type in the real games; the
# look task lists objects only (the light is always a desk lamp there: floor lamps stand on the
# floor, in no receptacle, so the PDDL ToggleObject action can never switch them on).
_TASK_PAIRS: dict[str, str] = {
    "pick_and_place_simple": (
        "AlarmClock>Desk AlarmClock>DiningTable AlarmClock>Dresser AlarmClock>Shelf Book>ArmChair "
        "Book>Bed Book>Cabinet Book>CoffeeTable Book>Desk Book>Dresser Book>SideTable Book>Sofa "
        "Bowl>CoffeeTable Bowl>Fridge Box>ArmChair Box>DiningTable Box>Dresser Box>Sofa "
        "Bread>Microwave ButterKnife>Drawer ButterKnife>SideTable CD>DiningTable CD>Dresser "
        "CD>Safe CD>Shelf CD>SideTable Candle>Cabinet Candle>Cart Candle>CounterTop Candle>Drawer "
        "Candle>Dresser Candle>SideTable Candle>Toilet CellPhone>ArmChair CellPhone>Bed "
        "CellPhone>Desk CellPhone>DiningTable CellPhone>Drawer CellPhone>Dresser CellPhone>Safe "
        "CellPhone>Shelf CellPhone>SideTable Cloth>Cart Cloth>CounterTop Cloth>Drawer "
        "Cloth>Toilet CreditCard>ArmChair CreditCard>CoffeeTable CreditCard>Desk "
        "CreditCard>DiningTable CreditCard>Drawer CreditCard>Shelf CreditCard>Sofa "
        "DishSponge>Cabinet DishSponge>Cart DishSponge>Toilet Egg>Fridge Egg>Microwave "
        "Fork>Drawer Glassbottle>Cabinet Glassbottle>CounterTop Glassbottle>DiningTable "
        "Glassbottle>Fridge HandTowel>Cabinet HandTowel>CounterTop HandTowel>GarbageCan "
        "HandTowel>Toilet Kettle>Cabinet Kettle>Shelf Kettle>StoveBurner KeyChain>ArmChair "
        "KeyChain>CoffeeTable KeyChain>Desk KeyChain>Drawer KeyChain>Dresser KeyChain>Ottoman "
        "KeyChain>Safe KeyChain>Shelf KeyChain>SideTable KeyChain>Sofa Knife>SideTable "
        "Laptop>ArmChair Laptop>Bed Laptop>Desk Laptop>Ottoman Laptop>SideTable Laptop>Sofa "
        "Lettuce>CounterTop Mug>Dresser Mug>SideTable Newspaper>ArmChair Newspaper>GarbageCan "
        "Newspaper>Ottoman Newspaper>Sofa Pan>CounterTop Pan>DiningTable Pen>Desk Pen>Drawer "
        "Pen>Shelf Pen>SideTable Pencil>Desk Pencil>Dresser Pencil>GarbageCan Pencil>Shelf "
        "Pencil>SideTable PepperShaker>CounterTop PepperShaker>Drawer PepperShaker>Shelf "
        "PepperShaker>SideTable Pillow>ArmChair Pillow>Ottoman Pillow>Sofa Plate>Dresser "
        "Potato>Microwave RemoteControl>ArmChair RemoteControl>CoffeeTable RemoteControl>Dresser "
        "RemoteControl>Ottoman RemoteControl>Sofa SaltShaker>DiningTable SoapBar>Cart "
        "SoapBar>Drawer SoapBar>GarbageCan SoapBottle>Cabinet SoapBottle>Cart "
        "SoapBottle>CounterTop SoapBottle>Drawer SoapBottle>GarbageCan SoapBottle>SideTable "
        "SoapBottle>Toilet SprayBottle>Cabinet SprayBottle>CounterTop SprayBottle>Drawer "
        "SprayBottle>GarbageCan SprayBottle>Toilet Statue>CoffeeTable Statue>Dresser "
        "Statue>SideTable TissueBox>CoffeeTable TissueBox>Dresser TissueBox>GarbageCan "
        "TissueBox>SideTable TissueBox>Toilet ToiletPaper>Drawer ToiletPaper>GarbageCan "
        "ToiletPaper>Shelf ToiletPaper>Toilet ToiletPaper>ToiletPaperHanger Tomato>DiningTable "
        "Tomato>Microwave Vase>CoffeeTable Vase>Safe Vase>SideTable Watch>CoffeeTable "
        "Watch>DiningTable Watch>Shelf WineBottle>DiningTable WineBottle>Shelf"
    ),
    "look_at_obj_in_light": (
        "AlarmClock Book Bowl Box CD CellPhone CreditCard KeyChain Laptop Mug Newspaper Pen "
        "Pencil Pillow Plate Statue TissueBox Vase Watch"
    ),
    "pick_clean_then_place_in_recep": (
        "Apple>DiningTable Apple>Fridge Apple>Microwave Apple>SideTable Bowl>Cabinet "
        "Bowl>DiningTable Bowl>Fridge Bowl>Microwave Bowl>Shelf ButterKnife>CounterTop "
        "ButterKnife>DiningTable ButterKnife>Drawer ButterKnife>SideTable Cloth>Cabinet "
        "Cloth>Cart Cloth>CounterTop Cloth>Drawer Cloth>Dresser Cloth>Shelf Cloth>Toilet "
        "Cup>Cabinet Cup>Microwave Cup>Shelf Cup>SideTable DishSponge>Cabinet DishSponge>Cart "
        "DishSponge>CounterTop DishSponge>Drawer DishSponge>Shelf DishSponge>Toilet "
        "Egg>CounterTop Egg>DiningTable Egg>Fridge Egg>GarbageCan Egg>Microwave Egg>SideTable "
        "Fork>CounterTop Fork>DiningTable Fork>Drawer Fork>SideTable Kettle>Cabinet "
        "Kettle>CounterTop Kettle>DiningTable Kettle>Shelf Kettle>StoveBurner Knife>CounterTop "
        "Knife>DiningTable Knife>Drawer Knife>SideTable Ladle>Cabinet Ladle>CounterTop "
        "Ladle>DiningTable Ladle>Drawer Lettuce>CounterTop Lettuce>DiningTable Lettuce>Fridge "
        "Lettuce>GarbageCan Lettuce>SideTable Mug>CoffeeMachine Pan>Cabinet Pan>CounterTop "
        "Pan>DiningTable Pan>Fridge Pan>StoveBurner Plate>Cabinet Plate>CounterTop "
        "Plate>DiningTable Plate>Fridge Plate>Microwave Plate>Shelf Pot>DiningTable Pot>Fridge "
        "Pot>Shelf Pot>StoveBurner Potato>CounterTop Potato>DiningTable Potato>Fridge "
        "Potato>GarbageCan Potato>Microwave Potato>SideTable SoapBar>Cabinet SoapBar>Cart "
        "SoapBar>CounterTop SoapBar>Drawer SoapBar>GarbageCan SoapBar>Shelf SoapBar>Toilet "
        "Spatula>CounterTop Spatula>DiningTable Spatula>Drawer Spatula>SideTable Spoon>CounterTop "
        "Spoon>DiningTable Spoon>Drawer Spoon>SideTable Tomato>CounterTop Tomato>DiningTable "
        "Tomato>Fridge Tomato>GarbageCan Tomato>Microwave Tomato>SideTable"
    ),
    "pick_heat_then_place_in_recep": (
        "Apple>CounterTop Apple>DiningTable Apple>Fridge Apple>GarbageCan Apple>SideTable "
        "Bread>CounterTop Bread>DiningTable Bread>Fridge Bread>GarbageCan Cup>Cabinet "
        "Cup>CounterTop Cup>DiningTable Cup>Fridge Cup>Shelf Cup>SideTable Egg>CounterTop "
        "Egg>DiningTable Egg>Fridge Egg>GarbageCan Egg>SideTable Mug>Cabinet Mug>CoffeeMachine "
        "Mug>Shelf Mug>SideTable Plate>Cabinet Plate>CounterTop Plate>DiningTable Plate>Fridge "
        "Plate>Shelf Plate>SideTable Potato>CounterTop Potato>DiningTable Potato>Fridge "
        "Potato>GarbageCan Potato>SideTable Tomato>CounterTop Tomato>DiningTable Tomato>Fridge "
        "Tomato>GarbageCan Tomato>SideTable"
    ),
    "pick_cool_then_place_in_recep": (
        "Apple>CounterTop Apple>DiningTable Apple>GarbageCan Apple>Microwave Apple>SideTable "
        "Bowl>Cabinet Bowl>CounterTop Bowl>DiningTable Bowl>Microwave Bowl>Shelf Bread>CounterTop "
        "Bread>DiningTable Bread>Microwave Cup>Cabinet Cup>DiningTable Cup>Microwave Cup>Shelf "
        "Cup>SideTable Egg>CounterTop Egg>GarbageCan Egg>Microwave Egg>SideTable "
        "Lettuce>CounterTop Lettuce>DiningTable Lettuce>GarbageCan Mug>Cabinet Mug>CoffeeMachine "
        "Mug>Microwave Mug>Shelf Mug>SideTable Pan>Cabinet Pan>CounterTop Pan>DiningTable "
        "Pan>StoveBurner Plate>Cabinet Plate>CounterTop Plate>DiningTable Plate>Microwave "
        "Plate>Shelf Pot>Cabinet Pot>CounterTop Pot>DiningTable Pot>Shelf Pot>StoveBurner "
        "Potato>CounterTop Potato>DiningTable Potato>GarbageCan Potato>Microwave Potato>SideTable "
        "Tomato>CounterTop Tomato>DiningTable Tomato>GarbageCan Tomato>Microwave "
        "WineBottle>Cabinet WineBottle>CounterTop WineBottle>DiningTable WineBottle>GarbageCan"
    ),
    "pick_two_obj_and_place": (
        "AlarmClock>Desk AlarmClock>Dresser AlarmClock>Shelf AlarmClock>SideTable Book>Bed "
        "Book>Desk Book>DiningTable Book>Drawer Book>Dresser Book>Sofa Bowl>CoffeeTable Bowl>Desk "
        "Bowl>Dresser Box>CoffeeTable Bread>Fridge CD>Desk CD>Drawer CD>Dresser CD>GarbageCan "
        "CD>Safe CD>Shelf Candle>Cabinet Candle>CounterTop Candle>Drawer Candle>Shelf "
        "Candle>Toilet CellPhone>ArmChair CellPhone>Bed CellPhone>Desk CellPhone>DiningTable "
        "CellPhone>Drawer CellPhone>Dresser CellPhone>Safe CellPhone>Shelf CellPhone>SideTable "
        "CellPhone>Sofa Cloth>Drawer Cloth>Shelf Cloth>Toilet CreditCard>ArmChair "
        "CreditCard>CoffeeTable CreditCard>Desk CreditCard>DiningTable CreditCard>Drawer "
        "CreditCard>Dresser CreditCard>Safe CreditCard>Shelf CreditCard>SideTable CreditCard>Sofa "
        "Cup>Cabinet Cup>CounterTop Cup>Microwave Cup>Shelf DishSponge>Cart DishSponge>Toilet "
        "Egg>Microwave Glassbottle>Fridge Glassbottle>Shelf HandTowel>CounterTop HandTowel>Toilet "
        "Kettle>Cabinet Kettle>DiningTable KeyChain>ArmChair KeyChain>Drawer KeyChain>Dresser "
        "KeyChain>Ottoman KeyChain>Shelf KeyChain>SideTable KeyChain>Sofa Knife>Drawer "
        "Ladle>Drawer Laptop>Bed Laptop>Desk Laptop>Ottoman Lettuce>Fridge Mug>Cabinet Mug>Desk "
        "Newspaper>ArmChair Newspaper>CoffeeTable Newspaper>Drawer Newspaper>GarbageCan "
        "Newspaper>Sofa Pan>CounterTop Pen>Desk Pen>Drawer Pen>Dresser Pen>GarbageCan Pen>Shelf "
        "Pen>SideTable Pencil>CoffeeTable Pencil>Desk Pencil>Drawer Pencil>Shelf Pencil>SideTable "
        "PepperShaker>Cabinet PepperShaker>DiningTable PepperShaker>Drawer PepperShaker>Shelf "
        "PepperShaker>SideTable Pillow>ArmChair Pillow>Ottoman Plate>CoffeeTable Pot>Shelf "
        "Potato>Fridge RemoteControl>ArmChair RemoteControl>CoffeeTable RemoteControl>Ottoman "
        "RemoteControl>Sofa SaltShaker>Cabinet SaltShaker>CounterTop SaltShaker>Drawer "
        "SaltShaker>Shelf SaltShaker>SideTable SoapBar>Cabinet SoapBar>Cart SoapBar>Drawer "
        "SoapBar>GarbageCan SoapBar>Shelf SoapBar>Toilet SoapBottle>Cabinet SoapBottle>Cart "
        "SoapBottle>CounterTop SoapBottle>Drawer SoapBottle>GarbageCan SoapBottle>Toilet "
        "Spatula>Drawer Spoon>Drawer Spoon>SideTable SprayBottle>Cabinet SprayBottle>Cart "
        "SprayBottle>CounterTop SprayBottle>Drawer SprayBottle>Dresser SprayBottle>GarbageCan "
        "SprayBottle>Toilet Statue>CoffeeTable Statue>DiningTable Statue>Dresser Statue>SideTable "
        "TissueBox>Cart TissueBox>CoffeeTable TissueBox>DiningTable TissueBox>Drawer "
        "TissueBox>GarbageCan TissueBox>Shelf TissueBox>SideTable TissueBox>Toilet "
        "ToiletPaper>Cabinet ToiletPaper>CounterTop ToiletPaper>Drawer ToiletPaper>Shelf "
        "ToiletPaper>SideTable ToiletPaper>Toilet Tomato>CounterTop Vase>CoffeeTable Vase>Desk "
        "Vase>DiningTable Watch>CoffeeTable Watch>Dresser Watch>Shelf Watch>SideTable "
        "WateringCan>Shelf WineBottle>Cabinet WineBottle>GarbageCan"
    ),
}

# Receptacles per room kind: type, fewest and most instances when present, chance of presence.
# Real rooms hold 14-33 receptacles; these ranges are cut down (a scene is trimmed to at most
# 12) so pddl2sas translation on load stays well under a second on a small CPU.
_LAYOUTS: dict[str, str] = {
    "kitchen": """
        Fridge 1 1 1.0      Microwave 1 1 1.0   SinkBasin 1 1 1.0     CounterTop 1 2 1.0
        Cabinet 1 4 1.0     Drawer 1 3 1.0      StoveBurner 1 2 1.0   CoffeeMachine 1 1 0.9
        GarbageCan 1 1 0.9  DiningTable 1 1 0.7 Toaster 1 1 0.4       Shelf 1 2 0.3
        SideTable 1 1 0.1
    """,
    "living": """
        Sofa 1 1 1.0        CoffeeTable 1 1 1.0 GarbageCan 1 1 0.9    SideTable 1 2 0.9
        ArmChair 1 2 0.7    Drawer 1 3 0.8      Shelf 1 2 0.6         Cabinet 1 2 0.3
        DiningTable 1 1 0.5 TVStand 1 1 0.4     Dresser 1 1 0.4       Ottoman 1 1 0.15
    """,
    "bedroom": """
        Bed 1 1 1.0         GarbageCan 1 1 0.9  Drawer 1 4 1.0        Shelf 1 3 0.6
        SideTable 1 2 0.7   Desk 1 1 0.75       Dresser 1 1 0.55      ArmChair 1 1 0.3
        LaundryHamper 1 1 0.25  Safe 1 1 0.2    Cabinet 1 2 0.3       DiningTable 1 1 0.1
    """,
    "bath": """
        Toilet 1 1 1.0      ToiletPaperHanger 1 1 1.0  SinkBasin 1 2 1.0  CounterTop 1 1 1.0
        GarbageCan 1 1 0.9  Cabinet 1 3 1.0     Drawer 1 3 0.7        HandTowelHolder 1 1 0.8
        TowelHolder 1 1 0.8 BathtubBasin 1 1 0.6  Shelf 1 2 0.4       Cart 1 1 0.15
    """,
}

# Objects per room kind: type, share of real rooms holding it, then where its instances sit
# (percent of instances per receptacle type; types under 3% dropped).
_OBJECTS: dict[str, str] = {
    "kitchen": """
        Apple 1.0 CounterTop 24 Fridge 24 DiningTable 15 Microwave 13 GarbageCan 12 SinkBasin 9
        Bowl 1.0 Cabinet 36 Fridge 21 CounterTop 21 DiningTable 15 SinkBasin 3
        Bread 1.0 CounterTop 55 DiningTable 31 Fridge 12
        ButterKnife 0.97 CounterTop 58 DiningTable 27 Drawer 8 SinkBasin 6
        Cup 1.0 Cabinet 23 CounterTop 21 Fridge 21 DiningTable 15 SinkBasin 9 Microwave 7
        DishSponge 1.0 CounterTop 26 Cabinet 24 Drawer 21 DiningTable 13 SinkBasin 7 GarbageCan 5
        Egg 1.0 Fridge 25 CounterTop 24 SinkBasin 13 GarbageCan 13 Microwave 12 DiningTable 12
        Fork 1.0 CounterTop 44 DiningTable 24 Drawer 22 SinkBasin 9
        Kettle 0.52 StoveBurner 41 CounterTop 26 Cabinet 24 DiningTable 7
        Knife 1.0 CounterTop 49 DiningTable 25 Drawer 20 SinkBasin 5
        Ladle 0.35 CounterTop 42 Cabinet 24 Drawer 18 DiningTable 14
        Lettuce 1.0 CounterTop 41 DiningTable 29 Fridge 23 SinkBasin 5
        Mug 1.0 CounterTop 28 CoffeeMachine 17 Cabinet 15 Fridge 14 DiningTable 10 Microwave 7
        Pan 1.0 StoveBurner 52 CounterTop 33 Cabinet 7 DiningTable 4 Fridge 4
        PepperShaker 1.0 Cabinet 33 CounterTop 31 DiningTable 16 Drawer 15 Shelf 3
        Plate 1.0 Cabinet 40 CounterTop 30 DiningTable 16 Fridge 9
        Pot 1.0 StoveBurner 74 CounterTop 14 Fridge 4 DiningTable 4 Cabinet 3
        Potato 1.0 CounterTop 29 Fridge 26 DiningTable 16 SinkBasin 11 Microwave 10 GarbageCan 6
        SaltShaker 1.0 Cabinet 32 CounterTop 31 DiningTable 18 Drawer 14
        SoapBottle 1.0 CounterTop 32 Cabinet 30 DiningTable 21 GarbageCan 11 Shelf 3
        Spatula 1.0 CounterTop 45 DiningTable 25 Drawer 21 SinkBasin 8
        Spoon 1.0 CounterTop 37 Drawer 28 DiningTable 22 SinkBasin 11
        Tomato 1.0 Fridge 33 CounterTop 30 DiningTable 20 GarbageCan 9 SinkBasin 7
        WineBottle 0.43 CounterTop 36 Cabinet 25 DiningTable 24 GarbageCan 9 Shelf 3
        Glassbottle 0.24 Cabinet 30 CounterTop 27 DiningTable 14 SinkBasin 10 Fridge 9
        Statue 0.16 CounterTop 52 Shelf 44 DiningTable 5
        Vase 0.16 CounterTop 34 Shelf 32 Cabinet 31
        CellPhone 0.11 Drawer 43 CounterTop 40 DiningTable 16
        CreditCard 0.09 CounterTop 46 Drawer 38 Shelf 16
    """,
    "living": """
        Box 1.0 DiningTable 26 Sofa 25 CoffeeTable 23 SideTable 8 Dresser 4 Cabinet 4 Shelf 3
        CreditCard 1.0 Sofa 19 CoffeeTable 15 ArmChair 13 Drawer 12 SideTable 11 DiningTable 9
        KeyChain 1.0 CoffeeTable 19 SideTable 16 Drawer 16 Sofa 12 ArmChair 9 DiningTable 8
        Laptop 1.0 Sofa 28 CoffeeTable 24 DiningTable 22 SideTable 8 Dresser 7 ArmChair 5
        Pillow 1.0 Sofa 81 ArmChair 19
        RemoteControl 1.0 CoffeeTable 24 Sofa 19 SideTable 13 DiningTable 10 Dresser 9 ArmChair 8
        Statue 0.97 CoffeeTable 25 DiningTable 20 Shelf 20 SideTable 19 Dresser 7
        Newspaper 0.61 Sofa 20 CoffeeTable 18 DiningTable 17 SideTable 14 Shelf 11 ArmChair 7
        Vase 0.57 Shelf 37 CoffeeTable 19 DiningTable 15 SideTable 11 Dresser 10
        Watch 0.5 CoffeeTable 26 Drawer 20 SideTable 18 DiningTable 11 Dresser 10 Shelf 4
        WateringCan 0.48 CoffeeTable 55 Shelf 37 SideTable 8
        Plate 0.35 DiningTable 51 CoffeeTable 22 Shelf 13 SideTable 10
        TissueBox 0.34 CoffeeTable 35 DiningTable 20 SideTable 20 Shelf 10 TVStand 7 Drawer 3
        Book 0.27 CoffeeTable 28 Dresser 24 Sofa 17 ArmChair 10 SideTable 9 DiningTable 9
        CellPhone 0.21 Dresser 19 SideTable 17 CoffeeTable 16 Sofa 13 Drawer 13 DiningTable 9
        Pen 0.19 CoffeeTable 33 SideTable 22 Dresser 22 Drawer 5 GarbageCan 4 DiningTable 4
        Pencil 0.16 SideTable 34 CoffeeTable 29 Drawer 9 Dresser 6 GarbageCan 6 Shelf 5
        Bowl 0.11 DiningTable 38 CoffeeTable 26 SideTable 8 Shelf 8
        Candle 0.1 SideTable 40 CoffeeTable 27 DiningTable 21 Dresser 3 Drawer 3
        Mug 0.05 SideTable 40 CoffeeTable 30 Shelf 30
        AlarmClock 0.05 SideTable 40 Shelf 30 Dresser 30
    """,
    "bedroom": """
        AlarmClock 1.0 Desk 34 Shelf 21 SideTable 20 Dresser 17 DiningTable 7
        Book 1.0 Bed 51 Desk 19 Drawer 12 Dresser 5 SideTable 4
        CD 1.0 Drawer 28 Desk 20 Dresser 14 SideTable 13 GarbageCan 8 Shelf 8 DiningTable 6
        CellPhone 1.0 Bed 29 Desk 17 Drawer 17 Dresser 10 SideTable 10 Shelf 8 DiningTable 3
        CreditCard 1.0 Drawer 30 Shelf 17 Desk 17 SideTable 16 Dresser 12 ArmChair 3
        KeyChain 1.0 Drawer 26 Desk 18 Shelf 15 SideTable 15 Dresser 13 DiningTable 4 Safe 4
        Laptop 1.0 Bed 74 Desk 18 Dresser 4
        Pen 1.0 Desk 28 Drawer 18 Shelf 15 Dresser 15 SideTable 14 DiningTable 6
        Pencil 1.0 Desk 23 Drawer 18 SideTable 18 Shelf 17 Dresser 12 DiningTable 6 GarbageCan 5
        Pillow 1.0 Bed 99
        Mug 0.51 Desk 36 Shelf 17 SideTable 16 Dresser 15 DiningTable 10 Cabinet 4
        Box 0.47 Desk 56 Shelf 44
        Bowl 0.45 Desk 44 Shelf 30 Dresser 14 DiningTable 6 SideTable 4
        Cloth 0.18 LaundryHamper 60 Drawer 20 Dresser 20
        Statue 0.14 Shelf 43 Dresser 27 Desk 24 SideTable 5
        TissueBox 0.13 Desk 38 Drawer 24 DiningTable 15 Shelf 12 SideTable 10
        RemoteControl 0.12 Drawer 34 Desk 29 SideTable 15 ArmChair 6 DiningTable 4
        Watch 0.07 Drawer 31 Shelf 20 DiningTable 16 Desk 15 Dresser 12 SideTable 6
        Vase 0.06 Shelf 46 Dresser 34 Desk 11 SideTable 9
        Newspaper 0.05 Desk 40 Bed 30 SideTable 30
        Plate 0.05 Desk 40 Dresser 30 Shelf 30
    """,
    "bath": """
        Candle 1.0 CounterTop 31 Toilet 30 Cabinet 14 Drawer 13 Shelf 7
        Cloth 1.0 BathtubBasin 33 Cabinet 20 CounterTop 16 Drawer 15 Shelf 5 SinkBasin 5 Toilet 3
        HandTowel 1.0 HandTowelHolder 96 CounterTop 4
        SoapBar 1.0 CounterTop 20 Toilet 16 SinkBasin 15 BathtubBasin 12 Cabinet 12 Drawer 11
        SoapBottle 1.0 CounterTop 30 Toilet 24 Cabinet 21 Shelf 9 GarbageCan 9 Drawer 3
        SprayBottle 1.0 CounterTop 32 Toilet 26 Cabinet 16 GarbageCan 10 Shelf 7 Cart 4
        ToiletPaper 1.0 Toilet 23 CounterTop 22 Cabinet 12 ToiletPaperHanger 12 Drawer 11
        Towel 1.0 TowelHolder 98
        TissueBox 0.25 CounterTop 35 Shelf 30 Drawer 19 Cabinet 5 Cart 4
        DishSponge 0.23 BathtubBasin 19 CounterTop 19 Drawer 18 SinkBasin 10 Shelf 9 Toilet 9
    """,
}

# Object affordances (identical for every instance of a type in the real games).
_TRAITS: str = """
    Apple cleanable heatable coolable sliceable
    Bowl isReceptacleObject cleanable coolable
    Box isReceptacleObject
    Bread heatable coolable sliceable
    ButterKnife cleanable
    Cloth cleanable
    Cup isReceptacleObject cleanable heatable coolable
    DishSponge cleanable
    Egg cleanable heatable coolable sliceable
    Fork cleanable
    Kettle cleanable
    Knife cleanable
    Ladle cleanable
    Lettuce cleanable coolable sliceable
    Mug isReceptacleObject cleanable heatable coolable
    Pan isReceptacleObject cleanable coolable
    Plate isReceptacleObject cleanable heatable coolable
    Pot isReceptacleObject cleanable coolable
    Potato cleanable heatable coolable sliceable
    SoapBar cleanable
    Spatula cleanable
    Spoon cleanable
    Tomato cleanable heatable coolable sliceable
    WineBottle coolable
"""

# alfworld.gen.constants.VAL_RECEPTACLE_OBJECTS for the static receptacles (sliced variants and
# objects no room here holds left out).
CAN_CONTAIN: dict[str, str] = {
    "ArmChair": "Book Box CellPhone Cloth CreditCard KeyChain Laptop Newspaper Pillow "
    "RemoteControl",
    "BathtubBasin": "Cloth DishSponge HandTowel SoapBar",
    "Bed": "Book CellPhone Laptop Newspaper Pillow",
    "Cabinet": "Book Bowl Box CD Candle Cloth Cup DishSponge Glassbottle HandTowel Kettle Ladle "
    "Mug Newspaper Pan PepperShaker Plate Pot SaltShaker SoapBar SoapBottle SprayBottle "
    "TissueBox ToiletPaper Vase WateringCan WineBottle",
    "Cart": "Candle Cloth DishSponge HandTowel Mug SoapBar SoapBottle SprayBottle Statue "
    "TissueBox ToiletPaper Vase",
    "CoffeeMachine": "Mug",
    "CoffeeTable": "AlarmClock Apple Book Bowl Box Bread ButterKnife CD Candle CellPhone Cloth "
    "CreditCard Cup DishSponge Egg Fork Glassbottle HandTowel Kettle KeyChain Knife Ladle "
    "Laptop Lettuce Mug Newspaper Pan Pen Pencil PepperShaker Plate Pot Potato RemoteControl "
    "SaltShaker SoapBar SoapBottle Spatula Spoon SprayBottle Statue TissueBox ToiletPaper "
    "Tomato Vase Watch WateringCan WineBottle",
    "CounterTop": "AlarmClock Apple Book Bowl Box Bread ButterKnife CD Candle CellPhone Cloth "
    "CreditCard Cup DishSponge Egg Fork Glassbottle HandTowel Kettle KeyChain Knife Ladle "
    "Laptop Lettuce Mug Newspaper Pan Pen Pencil PepperShaker Plate Pot Potato RemoteControl "
    "SaltShaker SoapBar SoapBottle Spatula Spoon SprayBottle Statue TissueBox ToiletPaper "
    "Tomato Vase Watch WateringCan WineBottle",
    "Desk": "AlarmClock Book Bowl Box CD Candle CellPhone Cloth CreditCard Cup Glassbottle "
    "KeyChain Laptop Mug Newspaper Pen Pencil Plate RemoteControl SoapBottle SprayBottle Statue "
    "TissueBox ToiletPaper Vase Watch WateringCan WineBottle",
    "DiningTable": "AlarmClock Apple Book Bowl Box Bread ButterKnife CD Candle CellPhone Cloth "
    "CreditCard Cup DishSponge Egg Fork Glassbottle HandTowel Kettle KeyChain Knife Ladle "
    "Laptop Lettuce Mug Newspaper Pan Pen Pencil PepperShaker Plate Pot Potato RemoteControl "
    "SaltShaker SoapBar SoapBottle Spatula Spoon SprayBottle Statue TissueBox ToiletPaper "
    "Tomato Vase Watch WateringCan WineBottle",
    "Drawer": "Book ButterKnife CD Candle CellPhone Cloth CreditCard DishSponge Fork HandTowel "
    "KeyChain Knife Ladle Newspaper Pen Pencil PepperShaker RemoteControl SaltShaker SoapBar "
    "SoapBottle Spatula Spoon SprayBottle TissueBox ToiletPaper Watch WateringCan",
    "Dresser": "AlarmClock Book Bowl Box CD Candle CellPhone Cloth CreditCard Cup Glassbottle "
    "KeyChain Laptop Mug Newspaper Pen Pencil Plate RemoteControl SprayBottle Statue TissueBox "
    "ToiletPaper Vase Watch WateringCan WineBottle",
    "Fridge": "Apple Bowl Bread Cup Egg Glassbottle Lettuce Mug Pan Plate Pot Potato Tomato "
    "WineBottle",
    "GarbageCan": "Apple Bread CD Cloth DishSponge Egg HandTowel Lettuce Newspaper Pen Pencil "
    "Potato SoapBar SoapBottle SprayBottle TissueBox ToiletPaper Tomato WineBottle",
    "HandTowelHolder": "HandTowel",
    "LaundryHamper": "Cloth",
    "Microwave": "Apple Bowl Bread Cup Egg Glassbottle Mug Plate Potato Tomato",
    "Ottoman": "Book Box CellPhone Cloth CreditCard KeyChain Laptop Newspaper Pillow "
    "RemoteControl",
    "Safe": "CD CellPhone CreditCard KeyChain Statue Vase Watch",
    "Shelf": "AlarmClock Book Bowl Box CD Candle CellPhone Cloth CreditCard Cup DishSponge "
    "Glassbottle HandTowel Kettle KeyChain Mug Newspaper Pen Pencil PepperShaker Plate Pot "
    "RemoteControl SaltShaker SoapBar SoapBottle SprayBottle Statue TissueBox ToiletPaper Vase "
    "Watch WateringCan WineBottle",
    "SideTable": "AlarmClock Apple Book Bowl Box Bread ButterKnife CD Candle CellPhone Cloth "
    "CreditCard Cup DishSponge Egg Fork Glassbottle HandTowel Kettle KeyChain Knife Ladle "
    "Laptop Lettuce Mug Newspaper Pan Pen Pencil PepperShaker Plate Pot Potato RemoteControl "
    "SaltShaker SoapBar SoapBottle Spatula Spoon SprayBottle Statue TissueBox ToiletPaper "
    "Tomato Vase Watch WateringCan WineBottle",
    "SinkBasin": "Apple Bowl ButterKnife Cloth Cup DishSponge Egg Fork Glassbottle HandTowel "
    "Kettle Knife Ladle Lettuce Mug Pan Plate Pot Potato SoapBar Spatula Spoon Tomato",
    "Sofa": "Book Box CellPhone Cloth CreditCard KeyChain Laptop Newspaper Pillow RemoteControl",
    "StoveBurner": "Kettle Pan Pot",
    "TVStand": "TissueBox",
    "Toaster": "",
    "Toilet": "Candle Cloth DishSponge HandTowel Newspaper SoapBar SoapBottle SprayBottle "
    "TissueBox ToiletPaper",
    "ToiletPaperHanger": "ToiletPaper",
    "TowelHolder": "Towel",
}

# Receptacles with doors; real games leave a few cabinets and drawers doorless (about 1 in 6).
OPENABLE: dict[str, float] = {
    "Fridge": 1.0, "Microwave": 1.0, "Safe": 1.0, "Cabinet": 0.85, "Drawer": 0.85,
}
# Where desk lamps stand in the real games (they must stand in a receptacle to be switched on).
LAMP_HOSTS: dict[str, int] = {"SideTable": 297, "Desk": 217, "Dresser": 152, "Shelf": 63,
                              "CoffeeTable": 12}
# Heights (metres) a receptacle's centre sits at, so generated ids look like ALFRED's.
HEIGHTS: dict[str, float] = {
    "Fridge": 0.0, "GarbageCan": 0.0, "Bed": 0.0, "Sofa": 0.0, "ArmChair": 0.0, "Toilet": 0.0,
    "DiningTable": 0.01, "CoffeeTable": 0.0, "Ottoman": 0.0, "LaundryHamper": 0.0, "Cart": 0.0,
    "BathtubBasin": 0.3, "Drawer": 0.5, "Cabinet": 0.4, "Desk": 0.0, "Dresser": 0.0,
    "SideTable": 0.0, "TVStand": 0.0, "Safe": 0.2, "Shelf": 0.8, "CounterTop": 0.95,
    "SinkBasin": 0.9, "Microwave": 0.9, "StoveBurner": 0.92, "CoffeeMachine": 0.9,
    "Toaster": 0.9, "ToiletPaperHanger": 0.7, "HandTowelHolder": 1.4, "TowelHolder": 1.1,
}


@dataclass(frozen=True, slots=True)
class ReceptacleSlot:
    """One receptacle type a room kind may hold: how many instances, and how likely at all."""

    rtype: str
    low: int
    high: int
    chance: float


@dataclass(frozen=True, slots=True)
class ObjectKind:
    """One object type a room kind may hold and where its instances usually sit."""

    otype: str
    chance: float
    places: tuple[tuple[str, int], ...]


def _parse_layout(text: str) -> tuple[ReceptacleSlot, ...]:
    words = text.split()
    return tuple(
        ReceptacleSlot(words[i], int(words[i + 1]), int(words[i + 2]), float(words[i + 3]))
        for i in range(0, len(words), 4)
    )


def _parse_objects(text: str) -> tuple[ObjectKind, ...]:
    kinds = []
    for line in text.strip().splitlines():
        otype, chance, *rest = line.split()
        places = tuple((rest[i], int(rest[i + 1])) for i in range(0, len(rest), 2))
        kinds.append(ObjectKind(otype, float(chance), places))
    return tuple(kinds)


LAYOUTS: dict[str, tuple[ReceptacleSlot, ...]] = {k: _parse_layout(v) for k, v in _LAYOUTS.items()}
OBJECTS: dict[str, tuple[ObjectKind, ...]] = {k: _parse_objects(v) for k, v in _OBJECTS.items()}
TRAITS: dict[str, tuple[str, ...]] = {
    line.split()[0]: tuple(line.split()[1:]) for line in _TRAITS.strip().splitlines()
}
HOLDS: dict[str, frozenset[str]] = {r: frozenset(v.split()) for r, v in CAN_CONTAIN.items()}


def _pair(word: str) -> tuple[str, str]:
    """``"Mug>CoffeeMachine"`` -> ``("Mug", "CoffeeMachine")``; a look task's ``"Mug"``: no recep"""
    obj, _, recep = word.partition(">")
    return obj, recep


TASK_PAIRS: dict[str, tuple[tuple[str, str], ...]] = {
    task: tuple(_pair(w) for w in text.split()) for task, text in _TASK_PAIRS.items()
}


def can_hold(rtype: str, otype: str) -> bool:
    return otype in HOLDS.get(rtype, frozenset())
