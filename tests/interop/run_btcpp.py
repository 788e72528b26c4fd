"""Tick an exported BehaviorTree.CPP v4 tree with the real BehaviorTree.CPP (behaviortreepy).

Usage: run_btcpp.py TREE.xml PATIENTS.json

PATIENTS.json is {"patient name": [{"pick": true, "seconds": 95.0}, ...], ...}: a scripted
patient per name, whose choices are taken in turn (a missing or `pick: false` entry stops).
For each patient the tree is loaded afresh, its custom nodes registered as simple actions
driven by the script (they write the session variables the tree's ScriptConditions read), and
ticked until it ends. Prints {"patient name": {"status": "SUCCESS", "visited": [ids]}, ...}, the
graph node ids (the actions' `name`s) in the order the tree ticked them.
"""
import json
import sys

import behaviortreepy as bt

CUSTOM_ACTIONS = [
    "Greet",
    "PresentAdvice",
    "ChooseActivity",
    "PerformActivity",
    "BreakPrompt",
    "Farewell",
    "End",
]


def run(xml, script):
    visited = []
    picks = list(script)
    factory = bt.BehaviorTreeFactory()

    def action(kind):
        def tick(node):
            visited.append(node.name())
            bb = node.config().blackboard
            if kind == "ChooseActivity":
                pick = bool(picks) and picks[0]["pick"]
                bb.set_bool("patient_stopped", not pick)
                if pick:
                    bb.set_string("option", "scripted")
            elif kind == "PerformActivity":
                seconds = picks.pop(0)["seconds"]
                bb.set_double("elapsed_s", bb.get_double("elapsed_s") + seconds)
                bb.set_int("activities_done", bb.get_int("activities_done") + 1)
            elif kind == "BreakPrompt":
                bb.set_bool("break_taken", True)
            return bt.NodeStatus.SUCCESS

        return tick

    for kind in CUSTOM_ACTIONS:
        factory.register_simple_action(kind, action(kind))
    factory.register_behavior_tree_from_text(xml)
    tree = factory.create_tree("RobotaSession")
    status = tree.tick_while_running(0)
    return {"status": str(status).split(".")[-1], "visited": visited}


def main(tree_path, patients_path):
    with open(tree_path, encoding="utf-8") as f:
        xml = f.read()
    with open(patients_path, encoding="utf-8") as f:
        patients = json.load(f)
    print(json.dumps({name: run(xml, script) for name, script in patients.items()}))


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
